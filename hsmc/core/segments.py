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

import numpy as np
import scipy.sparse as sp

__all__ = ["segment_features", "segment_labels"]


def segment_features(prev: np.ndarray, dest: np.ndarray, n_states: int,
                     length: int) -> sp.csr_matrix:
    """(n_segments, n_states + pairs) features of each stretch of ``length`` transitions:
    its sensor-state occupancy and its occupancy of (state row -> sensor state) moves,
    each square-root normalized (Hellinger) and weighted equally. Occupancy tells apart
    contexts that live in different places; the moves tell apart contexts that live in
    the same places but answer a command differently (controls reversed, a heavier
    pendulum). Sparse: only moves seen in the window get a column."""
    n = len(dest)
    seg = np.arange(n) // length
    m = int(seg[-1]) + 1 if n else 0
    _, pair = np.unique(prev * n_states + dest, return_inverse=True)
    parts = []
    for col, width in ((dest, n_states), (pair, int(pair.max()) + 1 if n else 0)):
        h = sp.csr_matrix((np.ones(n), (seg, col)), shape=(m, width))
        tot = np.asarray(h.sum(1)).ravel()
        h = sp.diags(1.0 / np.maximum(tot, 1.0)) @ h
        parts.append(h.sqrt() * np.sqrt(0.5))
    return sp.hstack(parts, format="csr")


def segment_labels(prev: np.ndarray, dest: np.ndarray, n_states: int, k: int, *,
                   length: int = 200, seed: int = 0) -> np.ndarray:
    """Label (0..k-1) of each transition from the k-means of its stretch's features.
    Deterministic: k-means++ with a fixed seed, best of a few starts by inertia."""
    from sklearn.cluster import KMeans

    z = segment_features(prev, dest, n_states, length)
    k = max(1, min(int(k), z.shape[0]))
    if k == 1:
        return np.zeros(len(dest), dtype=np.int64)
    km = KMeans(n_clusters=k, n_init=4, random_state=seed, algorithm="lloyd").fit(z)
    _, dense = np.unique(km.labels_, return_inverse=True)
    return dense[np.arange(len(dest)) // length].astype(np.int64)
