"""The arrays an EM fit's iterations write, allocated once per fit or once per job.

An iteration of :func:`hsmc.core.contexts.fit_models` writes about ten (T, k) arrays
(the leave-one-out factors, the switch mixes, the posteriors and responsibilities) and
one (R, P, k) array of pooled counts, each of them a megabyte on a 30 000-transition
window, and its closing M-step two more (R, P, k) arrays of scratch. Allocated afresh
every iteration, the allocator hands most of them back to the system when they are
freed and the next touch of that memory is a page fault: measured, about 25 000 minor
faults in one warm re-clustering job. A fit writes into one :class:`EMWork` instead, and
the held-out scores of a job (a dozen fits on the same transitions) lease theirs from
one :class:`WorkPool`, so the memory is faulted in once per job. No values change: the
kernels write every element they wrote into new arrays.

Safe to reuse because each iteration consumes the previous one's outputs (the
responsibilities) before it writes the next ones, and a workspace serves one fit at a
time (fits may run in threads: each leases its own, by one atomic ``list.pop``).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # (contexts imports this module)
    from .contexts import EMIndex

__all__ = ["EMWork", "WorkPool", "empty_rows"]

ROWS = ("stay", "sw", "mix", "gamma", "share", "stay_resp", "switched")  # (T, k)
CELLS = ("pooled", "counts", "back")  # (R, P, k)
MIN_CONTEXTS = 16  # contexts a pool's new store holds (its pages untouched until used)


def empty_rows(n: int, k: int) -> np.ndarray:
    """An uninitialized (n, k) array, for a kernel's output without a workspace."""
    return np.empty((n, k))


def _cells(index: EMIndex, k: int) -> tuple[int, int, int]:
    return (index.n_states * index.commands, index.n_states, k)


def _pooled_shape(index: EMIndex, k: int) -> tuple[int, int, int]:
    return (0, 0, 0) if index.nb is None else _cells(index, k)


class EMWork:
    """Output arrays for the compiled EM iteration of one fit over an
    :class:`hsmc.core.contexts.EMIndex`'s transitions with ``k`` contexts: ``stay``,
    ``sw`` (the leave-one-out factors), ``pooled`` (the neighbours' pooled counts,
    (R, P, k), or empty without neighbours), ``mix`` (the forward pass's switch mixes)
    and ``gamma``, ``share``, ``stay_resp``, ``switched`` (the posterior step's), and
    ``counts``, ``back`` (R, P, k) (the closing M-step's scratch, with ``pooled``): views
    of ``store`` (flat buffers, one per array), a previous fit's when it is large enough,
    else new ones for at least ``capacity`` contexts."""

    def __init__(self, index: EMIndex, k: int, store: list[np.ndarray] | None = None,
                 capacity: int = 0) -> None:
        n, cells = len(index.cur), _cells(index, k)
        size, c_size = n * k, cells[0] * cells[1] * k
        if store is None or store[0].size < size or store[-1].size < c_size:
            cap = max(k, capacity)  # contexts a new store holds
            store = ([np.empty(n * cap) for _ in ROWS]
                     + [np.empty(c_size // k * cap) for _ in CELLS])
        self.store = store
        for name, buf in zip(ROWS + CELLS, store, strict=True):
            setattr(self, name, (buf[:size] if name in ROWS else buf[:c_size]).reshape(
                (n, k) if name in ROWS else cells))
        if index.nb is None:
            self.pooled = np.zeros((0, 0, 0))

    @staticmethod
    def pooled_for(index: EMIndex, k: int) -> np.ndarray:
        """A new array for the pooled counts (R, P, k) of an
        :class:`hsmc.core.contexts.EMIndex`'s transitions; empty without neighbours."""
        shape = _pooled_shape(index, k)
        return np.empty(shape) if shape[0] else np.zeros(shape)


class WorkPool:
    """The workspaces of many fits on the same transitions (a job's held-out scores):
    a fit leases one and gives it back, and the next fit writes into the same memory."""

    def __init__(self) -> None:
        self._free: list[list[np.ndarray]] = []  # list.pop and list.append are atomic

    @contextmanager
    def lease(self, index: EMIndex, k: int) -> Iterator[EMWork]:
        """A workspace for one fit with ``k`` contexts over ``index``'s transitions, this
        thread's alone until the block ends. What the fit returns that lives in it (the
        posteriors) is overwritten by a later fit: read it inside the block."""
        # one atomic call, so two threads never take the same store (no lock: the core
        # imports no threading)
        try:
            store = self._free.pop()
        except IndexError:
            store = None
        work = EMWork(index, k, store, MIN_CONTEXTS)
        try:
            yield work
        finally:
            self._free.append(work.store)
