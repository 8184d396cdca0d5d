"""The paper's batch method, as the baseline: k-means prototypes over the whole run,
nearest-prototype states, duplicates dropped, row-normalized transition matrix T, and
Ng-Jordan-Weiss on the k leading eigenvectors of T with the true k, either on states
or on transitions-as-states."""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import eigs

from ..core.prototypes import nearest
from ..core.seeding import kmeans
from ..core.spectral import largest_component, njw_labels, symmetrize

__all__ = ["paper_states", "paper_labels"]


def paper_states(x: np.ndarray, n_prototypes: int = 150, seed: int = 0) -> np.ndarray:
    """Batch k-means discretization of standardized samples."""
    z = (x - x.mean(0)) / np.maximum(x.std(0), 1e-12)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cent, _ = kmeans(z, n_prototypes, seed=seed, n_iter=20)
    return nearest(z, cent)


def _njw_on_t(counts: sp.csr_matrix, k: int, seed: int) -> np.ndarray:
    keep = largest_component(symmetrize(counts))
    c = sp.csr_matrix(counts)[keep][:, keep]
    rows = np.asarray(c.sum(1)).ravel()
    t = sp.diags(1.0 / np.maximum(rows, 1e-12)) @ c
    if t.shape[0] <= 400:
        vals, vecs = np.linalg.eig(t.toarray())
        order = np.argsort(-vals.real)[:k]
        u = vecs[:, order].real
    else:
        v0 = np.random.default_rng(seed).standard_normal(t.shape[0])
        vals, vecs = eigs(t, k=k, which="LR", v0=v0, maxiter=20000, tol=1e-6)
        u = vecs.real
    out = np.full(counts.shape[0], -1, dtype=np.int64)
    out[keep] = njw_labels(u, k, seed=seed, n_init=10)
    return out


def paper_labels(states: np.ndarray, k: int, *, level: str = "state", seed: int = 0):
    """Per-sample context labels of the paper's method (duplicates carry the label of
    the last transition)."""
    move = np.r_[True, states[1:] != states[:-1]]
    seq = states[move]
    n = int(states.max()) + 1
    if level == "state":
        g = sp.csr_matrix((np.ones(len(seq) - 1), (seq[:-1], seq[1:])), shape=(n, n))
        lab = _njw_on_t(g, k, seed)
        return lab[states]
    pair = seq[:-1] * n + seq[1:]
    _, node = np.unique(pair, return_inverse=True)
    m = int(node.max()) + 1
    g = sp.csr_matrix((np.ones(len(node) - 1), (node[:-1], node[1:])), shape=(m, m))
    lab_node = _njw_on_t(g, k, seed)
    per_move = np.r_[-1, lab_node[node]]  # label of the transition ending at each move
    idx = np.cumsum(move) - 1
    return per_move[idx]
