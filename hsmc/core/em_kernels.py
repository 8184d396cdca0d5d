"""Compiled pieces of the E-step: the inner loops of every EM fit of a re-clustering job.

:func:`hsmc.core.contexts.loo_factors` forms each transition's stay and switch factors
from the window's soft counts with every count of the transition itself taken out. In
numpy that is about twenty (T, k) temporaries per EM iteration (gathers of the pair,
row and occupancy counts, then the back-off chain), and it was the largest single cost of
a re-clustering job (``make profile``). Here one pass over the transitions reads the
gathered counts in place and writes the two factors; a second kernel finishes the
forward-backward smoothing (posterior normalization and the within-context shares) in one
pass instead of five.

Bits: every element gets the same floating-point operations in the same order as the
numpy expression it replaces (no reductions happen here: the per-row sums are computed
by numpy before and passed in; ``(switch * w[c]) * entry`` keeps numpy's association),
so a job's partition and the learner's estimates are unchanged
(``tests/core/test_em_kernels.py`` compares the two paths exactly).
"""

from __future__ import annotations

import numpy as np

__all__ = ["loo_kernel", "normalize_and_share", "scatter_rows", "COMPILED"]


def _compiled():
    try:
        from numba import njit
    except ImportError:  # pragma: no cover - numba is a declared dependency
        return None

    @njit(cache=True, nogil=True)
    def loo(pair, prev, cur, pair_sum, rows, occ, occ_tot, stay_resp, occ_resp, glob,
            entry_prior, commands, pooled, pooled_rows, nb_prior, pair_tot, rows_tot,
            tot, trans_prior, keep, sw_w, out_stay, out_sw):  # pragma: no cover - compiled
        n, k = stay_resp.shape
        has_nb = pooled.shape[0] > 0
        for t in range(n):
            i, j, q = prev[t], cur[t], pair[t]
            for c in range(k):
                s = stay_resp[t, c]
                o = occ_resp[t, c]
                n_ij = pair_sum[q, c] - s
                n_i = rows[i, c] - s
                entry_j = ((occ[j, c] - o) + entry_prior * glob[j]) / (
                    (occ_tot[c] - o) + entry_prior)
                if commands > 1:
                    back = entry_j
                else:
                    entry_i = (occ[i, c] + entry_prior * glob[i]) / (occ_tot[c] + entry_prior)
                    d = 1.0 - entry_i
                    back = entry_j / (d if d >= 1e-12 or d != d else 1e-12)
                if has_nb:
                    back = (pooled[i, j, c] + nb_prior * back) / (pooled_rows[i, c] + nb_prior)
                if commands > 1:
                    g_ij = pair_tot[q] - tot[t]
                    g_i = rows_tot[i] - tot[t]
                    g_ij = g_ij if g_ij >= 0.0 or g_ij != g_ij else 0.0
                    g_i = g_i if g_i >= 0.0 or g_i != g_i else 0.0
                    back = (g_ij + trans_prior * back) / (g_i + trans_prior)
                n_ij = n_ij if n_ij >= 0.0 or n_ij != n_ij else 0.0
                n_i = n_i if n_i >= 0.0 or n_i != n_i else 0.0
                trans = (n_ij + trans_prior * back) / (n_i + trans_prior)
                out_stay[t, c] = keep * trans
                out_sw[t, c] = sw_w[c] * entry_j

    @njit(cache=True, nogil=True)
    def shares(gamma, gsum, alpha, a0, stay, sw, share):  # pragma: no cover - compiled
        n, k = gamma.shape
        for t in range(n):
            for c in range(k):
                gamma[t, c] = gamma[t, c] / gsum[t]
                before = a0[c] if t == 0 else alpha[t - 1, c]
                s_part = stay[t, c] * before
                denom = s_part + sw[t, c]
                share[t, c] = s_part / denom if denom > 0 else 0.0

    @njit(cache=True, nogil=True)
    def scatter(idx, vals, out):  # pragma: no cover - compiled
        for t in range(len(idx)):
            i = idx[t]
            for c in range(vals.shape[1]):
                out[i, c] += vals[t, c]

    return loo, shares, scatter


_LOO, _SHARES, _SCATTER = _compiled() or (None, None, None)
COMPILED = _LOO is not None


def scatter_rows(idx: np.ndarray, vals: np.ndarray, n_rows: int) -> np.ndarray:
    """(n_rows, k) sums of the rows of ``vals`` (T, k) grouped by ``idx`` (T,), added in
    transition order: the same bits as the sparse indicator product it replaces (whose
    rows hold their transitions in that order), without the product's overhead."""
    out = np.zeros((n_rows, vals.shape[1]))
    _SCATTER(idx, np.ascontiguousarray(vals, dtype=float), out)
    return out


def normalize_and_share(gamma: np.ndarray, alpha: np.ndarray, a0: np.ndarray,
                        stay: np.ndarray, sw: np.ndarray) -> np.ndarray:
    """In place: ``gamma`` rows normalized (by numpy's own row sums); returns each
    transition's within-context share of its posterior mass."""
    gsum = gamma.sum(axis=1)
    share = np.empty_like(gamma)
    c = np.ascontiguousarray
    _SHARES(gamma, gsum, c(alpha), c(a0, dtype=float), c(stay), c(sw), share)
    return share


def loo_kernel(pair, prev, cur, pair_sum, rows, occ, stay_resp, occ_resp, glob, *,
               entry_prior: float, commands: int, pooled: np.ndarray | None,
               nb_prior: float, trans_prior: float, switch: float,
               w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stay and switch factors (T, k) in one compiled pass (callers check ``COMPILED``
    and otherwise run the numpy expression). ``pooled``: the neighbours' pooled counts
    (R, P, k), or None without neighbours. ``w``: the normalized switch weights."""
    n, k = stay_resp.shape
    c = np.ascontiguousarray
    stay_resp, occ_resp = c(stay_resp, dtype=float), c(occ_resp, dtype=float)
    if commands > 1:  # numpy's own sums (their order is numpy's, not a loop's)
        tot = stay_resp.sum(1)
        pair_tot, rows_tot = pair_sum.sum(1), rows.sum(1)
    else:
        tot = pair_tot = rows_tot = np.zeros(0)
    if pooled is None:
        pooled, pooled_rows = np.zeros((0, 0, 0)), np.zeros((0, 0))
    else:
        pooled_rows = pooled.sum(axis=1)
    out_stay, out_sw = np.empty((n, k)), np.empty((n, k))
    _LOO(pair, prev, cur, c(pair_sum), c(rows), c(occ), c(occ.sum(0)), stay_resp, occ_resp,
         glob, float(entry_prior), int(commands), c(pooled), c(pooled_rows), float(nb_prior),
         pair_tot, rows_tot, tot, float(trans_prior), 1.0 - float(switch),
         c(switch * w), out_stay, out_sw)
    return out_stay, out_sw
