"""Compiled EM of the switching model: the inner loops of every fit of a re-clustering job.

An EM iteration of :func:`hsmc.core.contexts.fit_models` is three calls here plus the
forward and backward passes of :mod:`hsmc.core.recursion`, all ``nogil`` (the job runs in
a thread beside the service's receive path):

- :func:`loo_step`: the window's soft counts (by pair, row and landing state), the
  neighbours' pooled rows over the observed pairs only, and each transition's stay and
  switch factors with its own counts taken out (leave-one-out);
- :func:`posterior_step`: the posteriors, the within-context shares and the update of
  the responsibilities, the switch rate and the context weights;
- :func:`estimate_step`: the M-step that ends a fit (``trans`` and ``entry``).

In numpy the same iteration was some twenty (T, k) temporaries and dense (R, P, k)
arrays, and it was most of a job (``make profile``).

Bits: every element gets the same floating-point operations in the same order as the
numpy expression it replaces, and every sum is taken in numpy's own order (a contiguous
run pairwise, as numpy's ``pairwise_sum``; an outer axis row by row; a skipped zero term
would have added +0.0), so a job's partition and the learner's estimates do not depend on
numba (``tests/core/test_em_kernels.py`` compares whole fits with the numpy path).
"""


from __future__ import annotations

import numpy as np

from .em_work import EMWork, empty_rows
from .jit import COMPILED, njit
from .np_sums import outer_sums, pairwise_sum, row_sum, row_sums
from .pooling import pooled_cells, scatter_rows
from .recursion import flat_rows

__all__ = ["estimate_step", "loo_step", "posterior_follow", "posterior_step", "COMPILED"]


# Module-level kernels (not closures): numba's on-disk cache finds a kernel that calls
# other kernels only when they are globals; a closure recompiles in every process.


@njit(cache=True, nogil=True)
def _k_loo(pair, prev, cur, pair_sum, rows, occ, occ_tot, stay_resp, occ_resp, glob,
           entry_prior, commands, pooled, pooled_den, leave, nb_prior, pair_tot, rows_tot,
           tot, trans_prior, keep, sw_w, out_stay, out_sw):  # pragma: no cover - compiled
    # ``leave[i, c]``: 1 - entry_i (clipped), ``pooled_den[i, c]``: the pooled row's
    # denominator; per row, not per transition (one division less per element)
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
            back = entry_j if commands > 1 else entry_j / leave[i, c]
            if has_nb:
                back = (pooled[i, j, c] + nb_prior * back) / pooled_den[i, c]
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
def _k_leave(occ, occ_tot, glob, entry_prior):  # pragma: no cover - compiled
    # 1 - entry_i of every state and context, kept away from 0 (np.maximum(., 1e-12))
    p, k = occ.shape
    out = np.empty((p, k))
    for i in range(p):
        for c in range(k):
            entry_i = (occ[i, c] + entry_prior * glob[i]) / (occ_tot[c] + entry_prior)
            d = 1.0 - entry_i
            out[i, c] = d if d >= 1e-12 or d != d else 1e-12
    return out


@njit(cache=True, nogil=True)
def _k_loo_step(pair, prev, cur, n_pairs, n_rows, glob, commands, stay_resp, occ_resp,
             has_nb, pair_cell, ptr, idx, val, t_ptr, t_row, t_val, switch, sw_w,
             entry_prior, trans_prior, nb_prior, out_stay, out_sw,
             pooled):  # pragma: no cover - compiled
    # contexts.loo_factors (compiled): the sums, the pooled counts (into ``pooled``) and
    # the factors (into ``out_stay``, ``out_sw``)
    n, k = stay_resp.shape
    p = len(glob)
    pair_sum, rows, occ = np.zeros((n_pairs, k)), np.zeros((n_rows, k)), np.zeros((p, k))
    scatter_rows(pair, stay_resp, pair_sum)
    scatter_rows(prev, stay_resp, rows)
    scatter_rows(cur, occ_resp, occ)
    if has_nb:
        pooled_cells(pair_sum, pair_cell, n_rows, p, commands, ptr, idx, val, t_ptr,
                         t_row, t_val, pooled)
        pooled_den = outer_sums(pooled) + nb_prior  # (the same adds, once per row)
    else:
        pooled_den = np.zeros((0, 0))
    if commands > 1:
        tot, pair_tot, rows_tot = row_sums(stay_resp), row_sums(pair_sum), row_sums(rows)
    else:
        tot = pair_tot = rows_tot = np.zeros(0)
    occ_tot = outer_sums(occ.reshape(1, p, k))[0]
    leave = _k_leave(occ, occ_tot, glob, entry_prior) if commands == 1 else np.zeros((0, 0))
    _k_loo(pair, prev, cur, pair_sum, rows, occ, occ_tot, stay_resp, occ_resp, glob,
        entry_prior, commands, pooled, pooled_den, leave, nb_prior, pair_tot, rows_tot, tot,
        trans_prior, 1.0 - switch, sw_w, out_stay, out_sw)
    return out_stay, out_sw


@njit(cache=True, nogil=True)
def _k_posterior(alpha, logz, beta, a0, stay, sw, follows, flat, route, mix, gamma, share,
                 stay_resp, switched):  # pragma: no cover - compiled
    # contexts.smooth's tail and fit_models' update of the responsibilities, one pass.
    # With succession matrices (``follows`` not empty) a switch into c at t comes from
    # c' in proportion to alpha[t-1, c'] F_t[c', c], F_t = follows[route[t]] (with equal
    # rows, ``flat``: sum(alpha[t-1]) F_t[0, c]); without, from anywhere (m = 1: sw * 1.0
    # is sw's own bits). ``mix`` (n, k): those products as the forward pass computed them
    # (the same sums in the same order, :func:`hsmc.core.recursion.forward_mixes`).
    # Writes ``gamma``, ``share``, ``stay_resp`` and ``switched`` (n, k)
    n, k = alpha.shape
    routed = follows.shape[0] > 0
    mixed = mix.shape[0] > 0
    per_context, m = np.zeros(k), np.ones(k)
    for t in range(n):
        for c in range(k):
            gamma[t, c] = alpha[t, c] * beta[t, c]
        gsum = row_sum(gamma, t, k)
        before = a0 if t == 0 else alpha[t - 1]
        if mixed:
            for c in range(k):
                m[c] = mix[t, c]
        elif routed:
            f = follows[route[t]]
            if flat[route[t]]:
                total_before = 0.0
                for r in range(k):
                    total_before += before[r]
                for c in range(k):
                    m[c] = total_before * f[0, c]
            else:
                for c in range(k):
                    acc = 0.0
                    for r in range(k):
                        acc += before[r] * f[r, c]
                    m[c] = acc
        for c in range(k):
            g = gamma[t, c] / gsum
            gamma[t, c] = g
            s_part = stay[t, c] * before[c]
            denom = s_part + sw[t, c] * m[c]
            share[t, c] = s_part / denom if denom > 0 else 0.0
            stay_resp[t, c] = g * share[t, c]
            switched[t, c] = g * (1.0 - share[t, c])
            per_context[c] += switched[t, c]
    if k == 1:
        per_context[0] = pairwise_sum(switched[:, 0], 0, n)
    total = pairwise_sum(switched.ravel(), 0, n * k)
    return gamma, share, stay_resp, pairwise_sum(logz, 0, n), total, per_context


@njit(cache=True, nogil=True)
def m_step_sums(pair, cur, n_pairs, glob, stay_resp, occ_resp,
                entry_prior):  # pragma: no cover - compiled
    # what every M-step starts from: the soft counts by pair (n_pairs, k) and the entry
    # (P, k), each context's occupancy backed off to the global one (contexts._entry)
    k = stay_resp.shape[1]
    p = len(glob)
    pair_sum, occ = np.zeros((n_pairs, k)), np.zeros((p, k))
    scatter_rows(pair, stay_resp, pair_sum)
    scatter_rows(cur, occ_resp, occ)
    occ_tot = outer_sums(occ.reshape(1, p, k))[0]
    entry = np.empty((p, k))
    for j in range(p):
        for c in range(k):
            entry[j, c] = (occ[j, c] + entry_prior * glob[j]) / (occ_tot[c] + entry_prior)
    return pair_sum, entry


@njit(cache=True, nogil=True)
def _k_estimate_step(pair, prev, cur, n_pairs, n_rows, glob, commands, stay_resp, occ_resp,
                  has_nb, pair_cell, ptr, idx, val, t_ptr, t_row, t_val, entry_prior,
                  trans_prior, nb_prior, counts3, back, pooled):  # pragma: no cover
    # contexts.estimate_models (compiled): the same sums in numpy's order. ``counts3``,
    # ``back``, ``pooled`` (n_rows, P, k): its scratch arrays (a fit's workspace)
    k = stay_resp.shape[1]
    p = len(glob)
    pair_sum, entry = m_step_sums(pair, cur, n_pairs, glob, stay_resp, occ_resp,
                                  entry_prior)
    counts3[:] = 0.0
    counts = counts3.reshape(n_rows * p, k)
    for q in range(n_pairs):
        for c in range(k):
            counts[pair_cell[q], c] = pair_sum[q, c]
    rows = outer_sums(counts3)
    if commands > 1:
        for i in range(n_rows):
            back[i] = entry
    else:  # entry without the row's own state, renormalized (n_rows = P)
        for i in range(p):
            back[i] = entry
            for c in range(k):
                back[i, i, c] = 0.0
        norm = outer_sums(back)
        for i in range(p):
            for j in range(p):
                for c in range(k):
                    back[i, j, c] = back[i, j, c] / norm[i, c]
    if has_nb:
        pooled_cells(pair_sum, pair_cell, n_rows, p, commands, ptr, idx, val, t_ptr,
                         t_row, t_val, pooled)
        pooled_rows = outer_sums(pooled)
        for i in range(n_rows):
            for j in range(p):
                for c in range(k):
                    back[i, j, c] = ((pooled[i, j, c] + nb_prior * back[i, j, c])
                                     / (pooled_rows[i, c] + nb_prior))
    if commands > 1:  # clones of one shared model
        shared = row_sums(counts)  # (R P,): counts.sum(axis=2)
        shared_rows = np.empty(n_rows)
        for i in range(n_rows):
            shared_rows[i] = pairwise_sum(shared, i * p, p)
        for i in range(n_rows):
            for j in range(p):
                for c in range(k):
                    back[i, j, c] = ((shared[i * p + j] + trans_prior * back[i, j, c])
                                     / (shared_rows[i] + trans_prior))
    trans = np.empty((n_rows, p, k))
    for i in range(n_rows):
        for j in range(p):
            for c in range(k):
                trans[i, j, c] = ((counts3[i, j, c] + trans_prior * back[i, j, c])
                                  / (rows[i, c] + trans_prior))
    return trans, entry




def loo_step(ix, stay_resp: np.ndarray, occ_resp: np.ndarray, *, switch: float,
             weights: np.ndarray | None, trans_prior: float, entry_prior: float,
             nb_prior: float, work: EMWork | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`hsmc.core.contexts.loo_factors` in one compiled call (callers check
    ``COMPILED``): the soft counts, their neighbours' pooled rows and the factors, with
    every sum in numpy's order, so the same bits. ``ix``: the transitions'
    :class:`hsmc.core.contexts.EMIndex`. ``weights`` None: the switch factor without
    them (a succession matrix says where a switch lands). ``work``: the fit's arrays,
    written (``stay``, ``sw``, ``pooled``) instead of new ones."""
    c = np.ascontiguousarray
    n, k = stay_resp.shape
    out = ((empty_rows(n, k), empty_rows(n, k), EMWork.pooled_for(ix, k)) if work is None
           else (work.stay, work.sw, work.pooled))
    if weights is None:
        sw_w = np.full(k, float(switch))
    else:
        w = np.asarray(weights, dtype=float)
        sw_w = float(switch) * (w / w.sum())
    return _k_loo_step(ix.pair, ix.prev, ix.cur, ix.n_pairs, ix.n_states * ix.commands,
                       ix.glob, int(ix.commands), c(stay_resp, dtype=float),
                       c(occ_resp, dtype=float), ix.nb is not None, ix.pair_cell,
                       *ix.nb_arrays, float(switch), c(sw_w),
                       float(entry_prior), float(trans_prior), float(nb_prior), *out)


def estimate_step(ix, stay_resp: np.ndarray, occ_resp: np.ndarray, *, trans_prior: float,
                  entry_prior: float, nb_prior: float,
                  work: EMWork | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The M-step of :func:`hsmc.core.contexts.estimate_models` in one compiled call:
    ``trans`` (R, P, k) and ``entry`` (P, k), the same bits. ``work``: the fit's arrays,
    its scratch (``counts``, ``back``, ``pooled``) instead of new ones."""
    c = np.ascontiguousarray
    k = stay_resp.shape[1]
    shape = (ix.n_states * ix.commands, ix.n_states, k)
    scratch = ((np.empty(shape), np.empty(shape), EMWork.pooled_for(ix, k)) if work is None
               else (work.counts, work.back, work.pooled))
    return _k_estimate_step(ix.pair, ix.prev, ix.cur, ix.n_pairs,
                            ix.n_states * ix.commands, ix.glob, int(ix.commands),
                            c(stay_resp, dtype=float), c(occ_resp, dtype=float),
                            ix.nb is not None, ix.pair_cell, *ix.nb_arrays,
                            float(entry_prior), float(trans_prior), float(nb_prior),
                            *scratch)


def posterior_step(alpha: np.ndarray, logz: np.ndarray, beta: np.ndarray, a0: np.ndarray,
                   stay: np.ndarray, sw: np.ndarray, work: EMWork | None = None):
    """After the forward and backward passes, in one compiled call: the posteriors, each
    transition's within-context share of them, the within-context responsibilities, the
    total log-likelihood, and the switched mass in all and per context (the numpy steps
    of ``smooth`` and ``fit_models``, same bits). ``work``: the fit's arrays, written
    instead of new ones (they must not be inputs)."""
    c = np.ascontiguousarray
    k = alpha.shape[1]
    return _k_posterior(c(alpha), c(logz), c(beta), c(a0, dtype=float), c(stay), c(sw),
                        np.zeros((0, k, k)), np.zeros(0, np.bool_), np.zeros(0, np.int64),
                        np.zeros((0, k)), *_posterior_arrays(alpha.shape, work))


def _posterior_arrays(shape: tuple[int, int], work: EMWork | None) -> tuple[np.ndarray, ...]:
    """Where the posterior step writes gamma, share, stay_resp and switched: the fit's
    workspace, or new arrays."""
    if work is None:
        return tuple(empty_rows(*shape) for _ in range(4))
    return work.gamma, work.share, work.stay_resp, work.switched


def posterior_follow(alpha: np.ndarray, logz: np.ndarray, beta: np.ndarray, a0: np.ndarray,
                     stay: np.ndarray, sw: np.ndarray, routes, mix: np.ndarray | None = None,
                     work: EMWork | None = None):
    """:func:`posterior_step` for the model with succession matrices ``routes = (follows
    (R, k, k), route (T,))`` (:func:`hsmc.core.contexts.posterior_routed` is the numpy
    reference, same bits). ``mix``: the forward pass's switch mixes of these routes
    (:func:`hsmc.core.recursion.forward_mixes`), read instead of computed again.
    ``work``: the fit's arrays, written instead of new ones (they must not be inputs)."""
    c = np.ascontiguousarray
    follows, route = routes
    follows = c(follows, dtype=float)
    mix = np.zeros((0, alpha.shape[1])) if mix is None else c(mix, dtype=float)
    return _k_posterior(c(alpha), c(logz), c(beta), c(a0, dtype=float), c(stay), c(sw),
                        follows, flat_rows(follows), c(route, dtype=np.int64), mix,
                        *_posterior_arrays(alpha.shape, work))
