"""The neighbours' pooled counts of the compiled EM (:mod:`hsmc.core.em_kernels`) and the
held-out M-step (:mod:`hsmc.core.cell_kernels`): a row of a context's chain backs off to
the pooled rows of its state's nearest prototypes, and pooling is the largest sum of an
iteration (every observed pair of every neighbour of every row).

The sums are those of ``A @ counts`` with the neighbours' CSR matrix ``A``: each cell adds
its terms in ``A``'s row order, and a skipped zero term would have added +0.0, so the
kernels touch the observed pairs only and keep scipy's bits.
"""

from __future__ import annotations

import numpy as np

from .jit import njit
from .np_sums import outer_sums

__all__ = ["csr_apply", "first_pairs", "neighbour_arrays", "pool_row", "pooled_cells",
           "row_pairs", "scatter_rows"]


@njit(cache=True, nogil=True)
def scatter_rows(idx, vals, out):  # pragma: no cover - compiled
    # sums of the rows of vals grouped by idx, added in transition order: the bits of
    # the sparse indicator product (whose rows hold their transitions in that order)
    for t in range(len(idx)):
        i = idx[t]
        for c in range(vals.shape[1]):
            out[i, c] += vals[t, c]


@njit(cache=True, nogil=True)
def csr_apply(ptr, idx, val, x):  # pragma: no cover - compiled
    # scipy's csr_matvecs: A @ x for a dense (n, m) x, rows accumulated from zero
    out = np.zeros((len(ptr) - 1, x.shape[1]))
    for i in range(len(ptr) - 1):
        for jj in range(ptr[i], ptr[i + 1]):
            j, a = idx[jj], val[jj]
            for col in range(x.shape[1]):
                out[i, col] += a * x[j, col]
    return out


@njit(cache=True, nogil=True)
def first_pairs(pair_cell, p, n_rows):  # pragma: no cover - compiled
    # the pairs (sorted by cell, so by row) of row m are first[m]:first[m + 1]
    first = np.empty(n_rows + 1, np.int64)
    q = 0
    for m in range(n_rows + 1):
        while q < len(pair_cell) and pair_cell[q] // p < m:
            q += 1
        first[m] = q
    return first


@njit(cache=True, nogil=True)
def pool_row(i, pair_sum, col, first, ptr, idx, val, row):  # pragma: no cover - compiled
    # row i of pooled_cells (position mode) into ``row`` (P, k): for each neighbour m
    # of i in A's row order, the observed pairs (m, j) add to cell j
    row[:] = 0.0
    for e in range(ptr[i], ptr[i + 1]):
        m, a = idx[e], val[e]
        for q in range(first[m], first[m + 1]):
            j = col[q]
            for c in range(pair_sum.shape[1]):
                row[j, c] += a * pair_sum[q, c]


@njit(cache=True, nogil=True)
def pooled_cells(pair_sum, pair_cell, n_rows, n_states, commands, ptr, idx, val,
                  t_ptr, t_row, t_val, out):  # pragma: no cover - compiled
    # EMIndex.pooled_counts: the pair counts pooled over each row's neighbours, written
    # into ``out`` (n_rows, P, k)
    k, p = pair_sum.shape[1], n_states
    if commands == 1:
        # A @ counts touching only the observed pairs, one row i at a time (its slab
        # of ``out`` stays in cache): for each neighbour m of i in A's row order, the
        # observed pairs (m, j) add to cell (i, j). Each cell adds its terms in A's row
        # order, and a skipped zero term would have added +0.0: csr_apply's bits
        first = first_pairs(pair_cell, p, n_rows)
        col = pair_cell % p
        for i in range(n_rows):
            pool_row(i, pair_sum, col, first, ptr, idx, val, out[i])
        return out
    counts = np.zeros((n_rows * p, k))
    for q in range(len(pair_cell)):
        for c in range(k):
            counts[pair_cell[q], c] = pair_sum[q, c]
    flat = counts.reshape(p, commands, p * k)
    per_state = outer_sums(flat)  # (P, P k)
    near = per_state + csr_apply(ptr, idx, val, per_state)
    out3 = out.reshape(p, commands, p * k)
    for s in range(p):
        for u in range(commands):
            for col in range(p * k):
                out3[s, u, col] = near[s, col] - flat[s, u, col]
    return out


def row_pairs(ix) -> np.ndarray:
    """(P + 1,) where each row's pairs start among an :class:`hsmc.core.contexts.EMIndex`'s
    pairs (sorted by cell, so by row), position mode; built once per index."""
    if ix.first_pair is None:
        ix.first_pair = first_pairs(ix.pair_cell, ix.n_states, ix.n_states)
    return ix.first_pair


def neighbour_arrays(nb) -> tuple[np.ndarray, ...]:
    """The neighbours' CSR matrix as the kernels read it: its rows (indptr, indices, data)
    and its columns (the same, of its transpose). Empty without neighbours."""
    if nb is None:
        e = (np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0))
        return e + e
    if not nb.has_canonical_format:  # the sparse pooling relies on sorted, summed rows
        nb = nb.copy()
        nb.sum_duplicates()
    t = nb.T.tocsr()
    t.sort_indices()
    return (nb.indptr.astype(np.int64), nb.indices.astype(np.int64), nb.data,
            t.indptr.astype(np.int64), t.indices.astype(np.int64), t.data)
