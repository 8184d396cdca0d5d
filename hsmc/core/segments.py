"""Seeds from time: contexts that persist are found by what each stretch of the stream
looks like, not by where its transitions connect.

The transition-graph seeds (:mod:`hsmc.core.spectral`) cut the window's graph where few
transitions cross; that finds contexts whose states are visited apart (the paper's wall,
where the context changes every few readings and each manifold is its own chain). When a
context holds for hundreds of steps and its states overlap another's (a room among
rooms of similar size, an arm that touches one of several objects, a pendulum whose mass
changed), the graph has no such cut, but consecutive stretches of the stream are each
drawn from one context. Each stretch of ``length`` transitions is described by its
sensor-state occupancy (square-root normalized, so the distance between two stretches is
their Hellinger distance) and the stretches are clustered; every transition takes its
stretch's label. Both kinds of seed are candidates of the same held-out test, so the
world decides which one it is.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.cluster.vq import kmeans2

__all__ = ["segment_features", "segment_labels"]


def segment_features(dest: np.ndarray, n_states: int, length: int) -> np.ndarray:
    """(n_segments, n_states) square-root occupancy of each stretch of ``length``."""
    n = len(dest)
    seg = np.arange(n) // length
    m = int(seg[-1]) + 1 if n else 0
    h = np.zeros((m, n_states))
    np.add.at(h, (seg, dest), 1.0)
    return np.sqrt(h / np.maximum(h.sum(1, keepdims=True), 1.0))


def segment_labels(dest: np.ndarray, n_states: int, k: int, *, length: int = 200,
                   seed: int = 0) -> np.ndarray:
    """Label (0..k-1) of each transition from the k-means of its stretch's occupancy.
    Deterministic: k-means++ with a fixed seed, best of a few restarts by inertia."""
    z = segment_features(dest, n_states, length)
    k = max(1, min(int(k), len(z)))
    if k == 1:
        return np.zeros(len(dest), dtype=np.int64)
    best, best_cost = None, np.inf
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "one of the clusters is empty": handled below
        for r in range(4):
            cent, lab = kmeans2(z, k, minit="++", seed=seed + r, iter=30)
            cost = float(((z - cent[lab]) ** 2).sum())
            if cost < best_cost:
                best, best_cost = lab, cost
    _, dense = np.unique(best, return_inverse=True)
    return dense[np.arange(len(dest)) // length].astype(np.int64)
