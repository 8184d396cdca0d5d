"""Compiled pieces of the learner's per-block bookkeeping, each with its numpy reference.

Between re-clusterings a block of 100 samples costs about 2 microseconds a sample, most
of it in the fixed cost of a dozen small numpy calls per step of the block (one sample
per message, as a fleet of agents sends them, pays all of it for every sample). These
kernels do the window's count update and the change detector's CUSUM in one compiled
pass each, with the same floating-point operations in the same order as the numpy code
they replace, so the learner's state and estimates keep their bits:

- :func:`shift_counts`: the counts are integers held in floats (exact below 2^53), so
  adding and removing one in any order gives the same matrix as ``np.add.at``;
- :func:`cusum`: ``np.cumsum`` and ``np.minimum.accumulate`` are sequential, as is the loop;
- :func:`block_update`: the prototypes' mini-batch step (``np.bincount`` sums in sample
  order, the rest is elementwise) and a screen for novel samples whose "none" is certain
  (a margin of 1e-9 covers any summation order of the squared distances); when it is not
  certain the caller runs the exact numpy test.
"""

from __future__ import annotations

import numpy as np

from .jit import COMPILED, njit

__all__ = ["shift_counts", "cusum", "block_update", "COMPILED"]


def _shift_counts_np(counts, rows_out, cols_out, rows_in, cols_in) -> None:
    if len(rows_out):
        np.add.at(counts, (rows_out, cols_out), -1.0)
    if len(rows_in):
        np.add.at(counts, (rows_in, cols_in), 1.0)


def _cusum_np(start: float, lp: np.ndarray, expect: float, slack: float,
              threshold: float) -> tuple[float, int]:
    level = float(start)
    for t, x in enumerate(np.asarray(lp, dtype=float)):
        level = level + ((-x - expect) - slack)  # Page's recursion, one step at a time
        level = level if level > 0.0 or level != level else 0.0
        if level > threshold:
            return level, t
    return level, -1


# Module-level kernels, not closures: numba's on-disk cache finds a kernel that calls
# them (the fused per-batch path, :mod:`hsmc.core.fast_block`) only when they are globals.
@njit(cache=True, nogil=True)
def shift(counts, rows_out, cols_out, rows_in, cols_in):  # pragma: no cover - compiled
    for t in range(len(rows_out)):
        counts[rows_out[t], cols_out[t]] -= 1.0
    for t in range(len(rows_in)):
        counts[rows_in[t], cols_in[t]] += 1.0


@njit(cache=True, nogil=True)
def walk(start, lp, expect, slack, threshold):  # pragma: no cover - compiled
    # Page's recursion from the carried level, one step at a time: the same bits
    # however the stream is cut into batches (a cumulative sum per batch would not)
    level = start
    for t in range(len(lp)):
        level = level + ((-lp[t] - expect) - slack)
        level = level if (level > 0.0 or level != level) else 0.0
        if level > threshold:
            return level, t
    return level, -1


@njit(cache=True, nogil=True)
def block_step(x, states, centers, counts, usage, cap, decay, mean, scale, scaled,
               limit2):  # pragma: no cover - compiled
    n, d = x.shape
    p = centers.shape[0]
    m = np.zeros(p)
    sums = np.zeros((p, d))
    for i in range(n):
        s = states[i]
        m[s] += 1.0
        for j in range(d):
            sums[s, j] += x[i, j]
    for s in range(p):
        c = counts[s] + m[s]
        counts[s] = c if (c <= cap or c != c) else cap  # np.minimum(c, cap)
        if m[s] > 0:
            for j in range(d):
                centers[s, j] += (sums[s, j] - m[s] * centers[s, j]) / counts[s]
        usage[s] = usage[s] * decay + m[s]
    if not limit2 > 0.0:
        return m, True
    bound = limit2 * (1.0 - 1e-9)
    for i in range(n):
        acc = 0.0
        for j in range(d):
            v = (x[i, j] - mean[j]) / scale[j] - scaled[states[i], j]
            acc += v * v
        if not acc < bound:
            return m, False
    return m, True


_NB_SHIFT, _NB_WALK, _NB_UPDATE = (shift, walk, block_step) if COMPILED else (None, None, None)


def shift_counts(counts: np.ndarray, rows_out: np.ndarray, cols_out: np.ndarray,
                 rows_in: np.ndarray, cols_in: np.ndarray, compiled: bool = True) -> None:
    """In place: ``counts[rows_out, cols_out] -= 1`` and ``counts[rows_in, cols_in] += 1``
    for every pair (repeated pairs count every time, as ``np.add.at``)."""
    idx = [np.asarray(a, dtype=np.int64) for a in (rows_out, cols_out, rows_in, cols_in)]
    if len(idx[0]) != len(idx[1]) or len(idx[2]) != len(idx[3]):
        raise ValueError("shift_counts: rows and columns of unequal length")
    if compiled and _NB_SHIFT is not None and counts.flags.c_contiguous:
        _NB_SHIFT(counts, *idx)
    else:
        _shift_counts_np(counts, *idx)


def cusum(start: float, lp: np.ndarray, expect: float, slack: float, threshold: float,
          compiled: bool = True) -> tuple[float, int]:
    """One-sided CUSUM of the surprise ``-lp`` above ``expect + slack`` from ``start``:
    (level after the last step, -1) or, when a step's level exceeds ``threshold``,
    (a level, index of the first such step). ``lp`` must not be empty."""
    if compiled and _NB_WALK is not None:
        level, hit = _NB_WALK(float(start), np.asarray(lp, dtype=float), float(expect),
                              float(slack), float(threshold))
        return float(level), int(hit)
    return _cusum_np(start, lp, expect, slack, threshold)


def _block_update_np(x, states, centers, counts, usage, cap, decay, mean, scale, scaled,
                     limit2):
    """The numpy reference of :func:`block_update` (``Prototypes.update``'s own code)."""
    n_p = len(centers)
    m = np.bincount(states, minlength=n_p).astype(float)
    sums = np.stack([np.bincount(states, x[:, j], minlength=n_p) for j in range(x.shape[1])],
                    axis=1)
    counts[:] = np.minimum(counts + m, cap)
    won = m > 0
    centers[won] += (sums[won] - m[won, None] * centers[won]) / counts[won, None]
    usage[:] = usage * decay + m
    return m, not limit2 > 0.0  # no screen: the caller's exact test decides


def block_update(x, states, centers, counts, usage, cap: float, decay: float, mean, scale,
                 scaled, limit2: float, compiled: bool = True) -> tuple[np.ndarray, bool]:
    """One block of mini-batch k-means, in place on ``centers``, ``counts`` (capped at
    ``cap``) and ``usage`` (decayed by ``decay``): returns the block's win counts and
    whether it is certain that no sample is farther than ``sqrt(limit2)`` from its
    prototype in scaled coordinates (``mean``, ``scale``, ``scaled``: before the block);
    ``limit2 <= 0`` skips the screen."""
    fast = compiled and _NB_UPDATE is not None and all(
        a.flags.c_contiguous for a in (x, centers, counts, usage, scaled))
    fn = _NB_UPDATE if fast else _block_update_np
    m, sure = fn(x, np.asarray(states, dtype=np.int64), centers, counts, usage, float(cap),
                 float(decay), mean, scale, scaled, float(limit2))
    return m, bool(sure)
