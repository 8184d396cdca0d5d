"""Seeds from time: contexts that persist are found by what each stretch of the stream
looks like, not by where its transitions connect.

The transition-graph seeds (:mod:`hsmc.core.spectral`) cut the window's graph where few
transitions cross; that finds contexts whose states are visited apart (the paper's wall,
where the context changes every few readings and each manifold is its own chain). When a
context holds for hundreds of steps and its states overlap another's (a room among
rooms of similar size, an arm that touches one of several objects, a pendulum whose mass
changed), the graph has no such cut, but consecutive stretches of the stream are each
drawn from one context. Each stretch of ``length`` transitions is described by what
it visits and how it moves (see :func:`segment_features`) and the stretches are
clustered; every transition takes its stretch's label. Both kinds of seed are candidates
of the same held-out test, so the world decides which one it is.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp

from .seeding import kmeans

__all__ = ["LENGTH", "segment_features", "segment_labels"]

LENGTH = 200  # transitions per stretch: shorter than a stay, long enough to count on


def segment_features(prev: np.ndarray, dest: np.ndarray, n_states: int,
                     length: int = LENGTH) -> np.ndarray:
    """(n_segments, r) features of each stretch of ``length`` transitions: its sensor-state
    occupancy and its occupancy of (state row -> sensor state) moves, each square-root
    normalized (Hellinger) and weighted equally. Occupancy tells apart contexts that live
    in different places; the moves tell apart contexts that live in the same places but
    answer a command differently (controls reversed, a heavier pendulum). The moves make
    the raw features wide and sparse (a column per move seen); they are returned as exact
    coordinates in their own span (from the stretches' Gram matrix), which keeps every
    distance between stretches and has at most one column per stretch."""
    n = len(dest)
    seg = np.arange(n) // length
    m = int(seg[-1]) + 1 if n else 0
    _, pair = np.unique(prev * n_states + dest, return_inverse=True)
    gram = np.zeros((m, m))
    for col, width in ((dest, n_states), (pair, int(pair.max()) + 1 if n else 0)):
        h = sp.csr_matrix((np.ones(n), (seg, col)), shape=(m, width))
        tot = np.asarray(h.sum(1)).ravel()
        h = (sp.diags(1.0 / np.maximum(tot, 1.0)) @ h).sqrt()
        gram += 0.5 * (h @ h.T).toarray()
    vals, vecs = np.linalg.eigh(gram)
    keep = vals > 1e-12 * max(float(vals.max(initial=0.0)), 1e-300)
    return vecs[:, keep] * np.sqrt(vals[keep])


def segment_labels(features: np.ndarray, n: int, k: int, *, length: int = LENGTH,
                   seed: int = 0) -> np.ndarray:
    """Label (0..k-1) of each of ``n`` transitions from the k-means of its stretch's
    ``features`` (:func:`segment_features`, computed once for every k tried).
    Deterministic: k-means++ with fixed seeds, the best of four starts by inertia."""
    k = max(1, min(int(k), features.shape[0]))
    if k == 1 or features.shape[1] == 0:
        return np.zeros(n, dtype=np.int64)
    best, best_cost = None, np.inf
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "one of the clusters is empty": labels are re-dense
        for r in range(4):
            cent, lab = kmeans(features, k, seed=seed + r, n_iter=30)
            cost = float(((features - cent[lab]) ** 2).sum())
            if cost < best_cost:
                best, best_cost = lab, cost
    _, dense = np.unique(best, return_inverse=True)
    return dense[np.arange(n) // length].astype(np.int64)
