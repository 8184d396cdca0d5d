"""Spectral partition of a directed count graph (Ng-Jordan-Weiss).

The counts of a window are flows: C[i, j] = how often i -> j was seen, already weighted
by how often i is visited. The empirical chain is not reversible, so instead of methods
that assume detailed balance (PCCA+), we symmetrize the flow, A = C + C^T, restrict it
to its largest connected set and take the leading eigenvectors of D^-1/2 A D^-1/2 with a
sparse solver. Rows of the eigenvector matrix are normalized to unit length and grouped
by k-means (seeded, so a partition is deterministic).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg import qr, svd
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import eigsh

from .seeding import kmeans, lloyd

__all__ = ["Embedding", "embed", "choose_k", "njw_labels", "spectral_partition"]


@dataclass(frozen=True)
class Embedding:
    """Leading eigenpairs of the normalized affinity over the nodes in ``nodes``."""

    values: np.ndarray  # (m,) descending
    vectors: np.ndarray  # (n_kept, m)
    nodes: np.ndarray  # (n_kept,) indices into the original node set
    n_nodes: int


def symmetrize(counts: sp.spmatrix) -> sp.csr_matrix:
    """Flow plus its transpose, without self-loops."""
    a = sp.csr_matrix(counts, dtype=float)
    a = a + a.T
    a.setdiag(0.0)
    a.eliminate_zeros()
    return a


def largest_component(a: sp.csr_matrix) -> np.ndarray:
    """Indices of the largest connected set of an undirected graph."""
    _, comp = connected_components(a, directed=False)
    return np.flatnonzero(comp == np.argmax(np.bincount(comp)))


def embed(counts: sp.spmatrix, n_vectors: int, *, seed: int = 0) -> Embedding:
    """The top ``n_vectors`` eigenpairs of D^-1/2 (C + C^T) D^-1/2 on the largest
    connected set of the count graph."""
    a = symmetrize(counts)
    keep = largest_component(a)
    a = a[keep][:, keep]
    n = a.shape[0]
    deg = np.asarray(a.sum(axis=1)).ravel()
    dinv = sp.diags(1.0 / np.sqrt(deg))
    norm = dinv @ a @ dinv
    m = max(1, min(n_vectors, n - 2))
    if n <= 64 or m >= n - 1:
        vals, vecs = np.linalg.eigh(norm.toarray())
        vals, vecs = vals[-m:], vecs[:, -m:]
    else:
        v0 = np.random.default_rng(seed).standard_normal(n)
        vals, vecs = eigsh(norm, k=m, which="LA", v0=v0, tol=1e-6, maxiter=5000)
    order = np.argsort(-vals)
    return Embedding(vals[order], vecs[:, order], keep, counts.shape[0])


def choose_k(values: np.ndarray, k_min: int = 2, k_max: int | None = None) -> int:
    """Eigengap heuristic: the k maximizing lambda_k - lambda_{k+1}."""
    k_max = len(values) - 1 if k_max is None else min(k_max, len(values) - 1)
    if k_max < k_min:
        return max(1, min(k_min, len(values)))
    gaps = values[k_min - 1 : k_max] - values[k_min : k_max + 1]
    return int(k_min + np.argmax(gaps))


def cluster_qr(v: np.ndarray) -> np.ndarray:
    """Deterministic cluster assignment of a spectral embedding by column-pivoted QR
    (Damle, Minden and Ying), as in scikit-learn's ``assign_labels="cluster_qr"``."""
    k = v.shape[1]
    _, _, piv = qr(v.T, pivoting=True, mode="economic")
    ut, _, vt = svd(v[piv[:k], :].T)
    return np.abs(v @ (ut @ vt.conj())).argmax(axis=1)


def njw_labels(vectors: np.ndarray, k: int, *, seed: int = 0, n_init: int = 1) -> np.ndarray:
    """Labels of the row-normalized leading k eigenvectors: cluster_qr, polished by
    k-means from its centroids (plus ``n_init - 1`` seeded k-means++ restarts; the
    lowest within-cluster cost wins)."""
    u = vectors[:, :k]
    v = u / np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-12)
    if k <= 1:
        return np.zeros(len(v), dtype=np.int64)
    init = cluster_qr(v)
    starts = [np.vstack([v[init == j].mean(0) if np.any(init == j) else v[j] for j in range(k)])]
    best, best_cost = None, np.inf
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # an emptied cluster is handled by the restarts
        for r in range(n_init):
            if r < len(starts):
                cent, lab = lloyd(v, starts[r], 20)
            else:
                cent, lab = kmeans(v, k, seed=seed + r)
            cost = float(((v - cent[lab]) ** 2).sum())
            if cost < best_cost:
                best, best_cost = lab, cost
    return np.asarray(best, dtype=np.int64)


def spectral_partition(
    counts: sp.spmatrix, k: int | None = None, *, k_max: int = 16, seed: int = 0
) -> tuple[np.ndarray, Embedding]:
    """Labels (n_nodes,) in 0..k-1, -1 for nodes outside the largest connected set, and
    the embedding. ``k=None`` chooses k by the eigengap."""
    emb = embed(counts, (k if k else k_max) + 1, seed=seed)
    kk = k if k else choose_k(emb.values, 2, k_max)
    kk = max(1, min(kk, len(emb.nodes)))
    lab = njw_labels(emb.vectors, kk, seed=seed)
    out = np.full(emb.n_nodes, -1, dtype=np.int64)
    out[emb.nodes] = lab
    return out, emb
