"""The M-step at chosen cells only: what a held-out score reads of a fitted model.

A held-out score (:class:`hsmc.core.heldout.Scorer`) filters its spans with the fitted
models and reads ``trans[i, j]`` only at the (row, state) cells its spans cross, a few
thousand of the R x P. The dense M-step (:func:`hsmc.core.em_kernels.estimate_step`)
writes all R x P x k of them, with three divisions each, and on a small window that was
most of a fit (1.8 of 3.4 ms at 1 000 transitions, ``make profile``). This one works a
row at a time, only on the rows the cells are in: the row's counts, its back-off's
normalizer and its neighbours' pooled counts go into scratch rows the size of one state's
row (in cache), their sums are taken in the dense step's order over the whole row, and
only the cells asked for are divided out.

Bits: every cell gets the same floating-point operations in the same order as the dense
step; a row's sums run over all P states like :func:`hsmc.core.np_sums.outer_sums` (in
order from 0.0, or pairwise over a lone context's column), so the cells asked for are the
dense step's bits and the rest are left unwritten (``tests/core/test_cell_kernels.py``).
Position mode only (one row per state); with commands the dense step runs.
"""

from __future__ import annotations

import numpy as np

from .em_kernels import m_step_sums
from .jit import COMPILED, njit
from .np_sums import plane_sum
from .pooling import pool_row, row_pairs

__all__ = ["COMPILED", "estimate_cells"]


@njit(cache=True, nogil=True)
def _k_estimate_cells(pair, cur, n_pairs, glob, stay_resp, occ_resp, has_nb, pair_cell,
                      first, ptr, idx, val, entry_prior, trans_prior, nb_prior, cells,
                      trans):  # pragma: no cover - compiled
    # em_kernels._k_estimate_step (commands == 1) at ``cells`` (sorted flat i * P + j) only: writes
    # trans[i, j, :] there and returns entry (P, k)
    k = stay_resp.shape[1]
    p = len(glob)
    pair_sum, entry = m_step_sums(pair, cur, n_pairs, glob, stay_resp, occ_resp,
                                  entry_prior)
    col = pair_cell % p
    cnt, back, pool = np.empty((p, k)), np.empty((p, k)), np.empty((p, k))
    rows, norm, pool_rows = np.empty(k), np.empty(k), np.empty(k)
    a = 0
    while a < len(cells):
        i = cells[a] // p
        b = a
        while b < len(cells) and cells[b] // p == i:
            b += 1
        cnt[:] = 0.0  # row i of the dense counts, and its sums
        for q in range(first[i], first[i + 1]):
            for c in range(k):
                cnt[col[q], c] = pair_sum[q, c]
        plane_sum(cnt, rows)
        back[:] = entry  # the back-off: entry without the row's own state, renormalized
        for c in range(k):
            back[i, c] = 0.0
        plane_sum(back, norm)
        if has_nb:  # the neighbours' pooled row (pooled_cells, one row)
            pool_row(i, pair_sum, col, first, ptr, idx, val, pool)
            plane_sum(pool, pool_rows)
        for e in range(a, b):
            j = cells[e] % p
            for c in range(k):
                bk = back[j, c] / norm[c]
                if has_nb:
                    bk = (pool[j, c] + nb_prior * bk) / (pool_rows[c] + nb_prior)
                trans[i, j, c] = (cnt[j, c] + trans_prior * bk) / (rows[c] + trans_prior)
        a = b
    return trans, entry


def estimate_cells(index, stay_resp: np.ndarray, occ_resp: np.ndarray, cells: np.ndarray,
                   trans: np.ndarray, *, trans_prior: float, entry_prior: float,
                   nb_prior: float) -> tuple[np.ndarray, np.ndarray]:
    """The dense M-step's ``trans`` at ``cells`` (sorted, unique flat ``i * P + j``),
    written into ``trans`` (P, P, k), whose other cells are left as they were, and
    ``entry`` (P, k): the same bits. Position mode (``index.commands == 1``); callers
    check ``COMPILED``."""
    if index.commands != 1:
        raise ValueError("estimate_cells: position mode only (one row per state)")
    c = np.ascontiguousarray
    ptr, idx, val = index.nb_arrays[:3]
    return _k_estimate_cells(index.pair, index.cur, index.n_pairs, index.glob,
                             c(stay_resp, dtype=float), c(occ_resp, dtype=float),
                             index.nb is not None, index.pair_cell, row_pairs(index), ptr,
                             idx, val, float(entry_prior), float(trans_prior),
                             float(nb_prior), c(cells, dtype=np.int64), trans)
