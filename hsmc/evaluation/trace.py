"""A run's per-sample estimates over time, downsampled, for pictures.

Why a separate record: the metrics need every sample, but a figure needs only a few
thousand points, and the learner's posterior columns change from batch to batch (each
estimate names its own level-1 context ids). :class:`Trace` puts them on one set of
columns, so ``hsmc eval --plot`` and the recording views draw from the same arrays.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Trace", "posterior_columns", "trace_of_parts"]


@dataclass(frozen=True)
class Trace:
    """Estimates at the samples ``sample`` (indices into the run): MAP context per level
    (level 1 first, -1 before the first partition), the level-1 posterior over the columns
    ``context_ids``, surprise in bits, and where known the true configuration, the first
    motor and sensor dimensions and the phase starts of a scheduled world."""

    sample: np.ndarray  # (n,)
    contexts: np.ndarray  # (n, levels)
    context_ids: np.ndarray  # (K,)
    posterior: np.ndarray  # (n, K)
    surprise: np.ndarray  # (n,)
    truth: np.ndarray | None = None  # (n,)
    motor: np.ndarray | None = None  # (n,)
    sensor: np.ndarray | None = None  # (n,)
    phase_starts: Sequence[int] = field(default_factory=tuple)

    def __len__(self) -> int:
        return len(self.sample)


def posterior_columns(ids: Sequence[np.ndarray], posts: Sequence[np.ndarray]
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(sorted union of ids, stacked posterior on those columns): each block's posterior
    ``posts[i]`` has the columns ``ids[i]``; a context not in a block has probability 0."""
    all_ids = (np.unique(np.concatenate([np.asarray(i, dtype=np.int64) for i in ids]))
               if ids else np.zeros(0, dtype=np.int64))
    rows = sum(len(p) for p in posts)
    out = np.zeros((rows, len(all_ids)))
    r = 0
    for i, p in zip(ids, posts, strict=True):
        if len(i):
            out[r : r + len(p), np.searchsorted(all_ids, i)] = p
        r += len(p)
    return all_ids, out


def trace_of_parts(parts: Sequence, start: int, every: int, truth: np.ndarray | None = None,
                   phase_starts: Sequence[int] = ()) -> Trace:
    """Every ``every``-th sample from ``start`` on, of the learner's estimate blocks
    ``parts`` (each with ``states``, ``contexts``, ``context_ids``, ``posterior`` and
    ``surprise``); sample indices are counted from ``start``, ``truth`` is indexed the
    same way."""
    ids, posts, ctx, bits, sel_all = [], [], [], [], []
    pos = 0
    for p in parts:
        n = len(p.states)
        first = max(start, pos)
        first += (-(first - start)) % every
        sel = np.arange(first, pos + n, every)
        if len(sel):
            ids.append(p.context_ids)
            posts.append(p.posterior[sel - pos])
            ctx.append(p.contexts[sel - pos])
            bits.append(p.surprise[sel - pos])
            sel_all.append(sel - start)
        pos += n
    context_ids, posterior = posterior_columns(ids, posts)
    sample = np.concatenate(sel_all) if sel_all else np.zeros(0, dtype=np.int64)
    return Trace(sample=sample, contexts=np.vstack(ctx), context_ids=context_ids,
                 posterior=posterior, surprise=np.concatenate(bits),
                 truth=None if truth is None else np.asarray(truth)[sample],
                 phase_starts=tuple(int(s) for s in phase_starts))
