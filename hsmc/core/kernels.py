"""Compiled pieces of the learner's per-block bookkeeping, each with its numpy reference.

Between re-clusterings a block of 100 samples costs about 2 microseconds a sample, most
of it in the fixed cost of a dozen small numpy calls per step of the block (one sample
per message, as a fleet of agents sends them, pays all of it for every sample). These
kernels do the window's count update and the change detector's CUSUM in one compiled
pass each, with the same floating-point operations in the same order as the numpy code
they replace, so the learner's state and estimates keep their bits:

- :func:`shift_counts`: the counts are integers held in floats (exact below 2^53), so
  adding and removing one in any order gives the same matrix as ``np.add.at``;
- :func:`cusum`: ``np.cumsum`` and ``np.minimum.accumulate`` are sequential, as is the loop.
"""

from __future__ import annotations

import numpy as np

__all__ = ["shift_counts", "cusum", "COMPILED"]


def _shift_counts_np(counts: np.ndarray, drop: np.ndarray, chain: np.ndarray) -> None:
    if len(drop) > 1:
        np.add.at(counts, (drop[:-1], drop[1:]), -1.0)
    if len(chain) > 1:
        np.add.at(counts, (chain[:-1], chain[1:]), 1.0)


def _cusum_np(start: float, lp: np.ndarray, expect: float, slack: float,
              threshold: float) -> tuple[float, int]:
    walk = start + np.cumsum(-lp - expect - slack)
    level = walk - np.minimum(np.minimum.accumulate(walk), 0.0)
    hit = np.flatnonzero(level > threshold)
    return float(level[-1]), int(hit[0]) if len(hit) else -1


def _compiled():
    try:
        from numba import njit
    except ImportError:  # pragma: no cover - numba is a declared dependency
        return None, None

    @njit(cache=True, nogil=True)
    def shift(counts, drop, chain):  # pragma: no cover - compiled
        for t in range(len(drop) - 1):
            counts[drop[t], drop[t + 1]] -= 1.0
        for t in range(len(chain) - 1):
            counts[chain[t], chain[t + 1]] += 1.0

    @njit(cache=True, nogil=True)
    def walk(start, lp, expect, slack, threshold):  # pragma: no cover - compiled
        acc = 0.0
        low = np.inf
        level = 0.0
        for t in range(len(lp)):
            step = (-lp[t] - expect) - slack
            acc = step if t == 0 else acc + step  # np.cumsum of the steps, then + start
            w = start + acc
            low = low if (low <= w or low != low) else w  # np.minimum.accumulate
            floor = low if (low <= 0.0 or low != low) else 0.0  # np.minimum(., 0.0)
            level = w - floor
            if level > threshold:
                return level, t
        return level, -1

    return shift, walk


_NB_SHIFT, _NB_WALK = _compiled()
COMPILED = _NB_SHIFT is not None


def shift_counts(counts: np.ndarray, drop: np.ndarray, chain: np.ndarray,
                 compiled: bool = True) -> None:
    """In place: remove the transitions of the state sequence ``drop`` from ``counts`` and
    add those of ``chain`` (sequences of fewer than two states have none)."""
    if compiled and _NB_SHIFT is not None and counts.flags.c_contiguous:
        _NB_SHIFT(counts, np.asarray(drop, dtype=np.int64), np.asarray(chain, dtype=np.int64))
    else:
        _shift_counts_np(counts, drop, chain)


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
