"""Per-context predictive models and their refinement by EM over the window.

A context is a Markov chain over prototype states. The stream is modelled as a sticky
switching process: at each (duplicate-free) transition the agent stays in its context
with probability 1 - s and moves by that context's P(next | current), or with
probability s the world switches and the new state is drawn from the new context's
occupancy. A row of P(next | current, c) is sparse (a few hundred counts over as many
next states), so it backs off to the pooled rows of the current state's nearest
prototypes in the same context: the shape of a step is shared by neighbouring states.
Without that back-off, splitting one manifold into pieces predicts better only because
each piece's occupancy is a better prior than the whole one, and the held-out score
would prefer contexts that are not there. The spectral partition only seeds the models;
EM over the window then explains the cross-context transitions at every switch by the
switch term, instead of letting them pollute the contexts (the reason the paper's
partition caps its accuracy).

Where a switch lands is either one weight per context (``weights``, the flat model) or,
at a jump, a row of a succession matrix (:mod:`hsmc.core.succession`).

With commands (``commands`` = U > 1, see :mod:`hsmc.core.discretizer`) a row of the
model is a (sensor state, command) pair ``i = s * U + u`` and its columns are sensor
states: P(s' | s, u, c). The sequence's states are rows; what a transition lands in is
``cur // U``. With U = 1 rows and columns are the same states.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from .cell_kernels import estimate_cells
from .em_kernels import (
    COMPILED,
    estimate_step,
    loo_step,
    posterior_follow,
    posterior_step,
)
from .em_work import EMWork
from .landing import landing_factor, occupancy
from .pooling import neighbour_arrays
from .recursion import backward, filter_chain, forward, forward_mixes
from .succession import JUMP, follow_pair, jump_route, posterior_routed, succession, together

__all__ = ["ContextModels", "fit_models", "estimate_models", "loo_factors", "posteriors",
           "smooth"]


@dataclass(frozen=True)
class ContextModels:
    """Frozen per-context models. ``trans[i, j, c]`` = P(j | i, c), ``entry[j, c]`` =
    P(state j | switch into c), ``weights[c]`` = P(switch lands in c), ``switch`` = s;
    ``commands``: rows per state (row ``i`` lands in state ``j = cur // commands``);
    ``follow[c', c]`` = P(switch lands in c | it leaves c' by a jump), which replaces
    ``weights`` at jumps (None: the flat model); ``near`` (P, m): the nearest prototypes
    of each state that tell a jump from a local move (the job's neighbours)."""

    trans: np.ndarray  # (P * commands, P, k)
    entry: np.ndarray  # (P, k)
    weights: np.ndarray  # (k,)
    switch: float
    commands: int = 1
    follow: np.ndarray | None = None  # (k, k), rows sum to 1
    near: np.ndarray | None = None  # (P, m) state indices, with follow
    landing: np.ndarray | None = None  # (R, P) one chain's rows: where a switch lands
    landing_mix: float = 0.0  # the share of a switch's landing the state left decides

    @property
    def n_contexts(self) -> int:
        return self.trans.shape[2]

    @property
    def n_states(self) -> int:
        return self.trans.shape[1]

    def factors(self, prev: np.ndarray, cur: np.ndarray,
                route: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Stay and switch likelihood factors (T, k) of the transitions prev -> cur (with
        ``follow``, the switch factor leaves where it lands to that matrix; with
        ``landing``, a switch at a jump lands partly by the state left). ``route``: the
        transitions' jump routes when the caller has them (:meth:`routes`), else they
        are found from ``near``."""
        dest = _dest(cur, self.commands)
        stay = (1.0 - self.switch) * self.trans[prev, dest]
        if self.follow is not None:
            sw = self.switch * self.entry[dest]
        else:
            sw = self.switch * self.weights * self.entry[dest]
        if self.landing is not None and self.landing_mix > 0:
            if route is None:
                route = jump_route(prev, dest, self.near, self.commands)
            sw = sw * landing_factor(self.landing, self.landing_z, prev, dest,
                                     self.landing_mix, route == JUMP)
        return stay, sw

    @cached_property
    def landing_z(self) -> np.ndarray:
        """(R, k) each landing row's mass on each context's states (its entry)."""
        return self.landing @ self.entry

    def routes(self, prev: np.ndarray, cur: np.ndarray):
        """Where each transition's switch lands, for the recursions: ``(follows, route)``,
        the flat weights' rows (route 0, a local move) and ``follow`` (route 1, a jump);
        None for the flat model."""
        if self.follow is None:
            return None
        return (self.follows, jump_route(prev, _dest(cur, self.commands), self.near,
                                         self.commands))

    @cached_property
    def follows(self) -> np.ndarray:
        """(2, k, k) the routes' matrices (:func:`hsmc.core.succession.follow_pair`), built
        once per model: the tracker's filter asks for them every batch."""
        return follow_pair(self.weights, self.follow)


def _dest(cur: np.ndarray, commands: int) -> np.ndarray:
    return cur // commands if commands > 1 else cur


def landing_rows(index: EMIndex, trans_prior: float, entry_prior: float) -> np.ndarray:
    """(R, P) one chain's rows of these transitions (one context, the learner's priors
    and neighbours' back-off), built once per index: where a switch lands from each row."""
    if index.landing is None:
        ones = np.ones((len(index.cur), 1))
        m = estimate_models(index.prev, index.cur * index.commands if index.commands > 1
                            else index.cur, ones, ones, index.n_states, switch=0.1,
                            weights=np.ones(1), trans_prior=trans_prior,
                            entry_prior=entry_prior, neighbours=index.neighbours,
                            commands=index.commands, index=index)
        index.landing = np.ascontiguousarray(m.trans[:, :, 0])
    return index.landing


def _counts(prev, cur, stay_resp, occ_resp, p, commands=1):
    k = stay_resp.shape[1]
    r = p * commands
    occ = occupancy(cur, occ_resp, p)
    flat = prev * p + cur
    counts = np.stack(
        [np.bincount(flat, stay_resp[:, c], minlength=r * p) for c in range(k)], axis=1
    ).reshape(r, p, k)
    glob = np.bincount(cur, minlength=p).astype(float) + 1.0
    return counts, occ, glob / glob.sum()


def _entry(occ, glob, entry_prior):
    return (occ + entry_prior * glob[:, None]) / (occ.sum(0) + entry_prior)


def neighbour_matrix(neighbours: np.ndarray | None, n_states: int):
    """Sparse (P, P) indicator of each state's nearest prototypes (None: no pooling)."""
    if neighbours is None or neighbours.size == 0:
        return None
    import scipy.sparse as sp

    rows = np.repeat(np.arange(n_states), neighbours.shape[1])
    return sp.csr_matrix((np.ones(rows.size), (rows, neighbours.ravel())),
                         shape=(n_states, n_states))


def _pooled(counts: np.ndarray, nb, commands: int = 1) -> np.ndarray:
    """Counts (R, P, k) pooled over each row's neighbours: sum over m in N(i) of C[m].

    ``nb`` is over sensor states. With commands the neighbours of row (s, u) are every
    command at s and at s's neighbours, the row itself excluded
    (:func:`hsmc.core.discretizer.row_neighbours`); summed per state first, that is one
    (P, P) product instead of an (R, R) one."""
    r, p, k = counts.shape
    if commands == 1:
        return np.asarray(nb @ counts.reshape(r, p * k)).reshape(r, p, k)
    per_state = counts.reshape(p, commands, p * k).sum(1)  # (P, P k)
    near = per_state + np.asarray(nb @ per_state)
    return (near[:, None, :] - counts.reshape(p, commands, p * k)).reshape(r, p, k)


def _backoff(entry, commands=1):
    """Row i of the back-off: entry without i itself (the sequence has no self-moves).
    With commands a row may land in its own sensor state (another command changed the
    state index, not the reading): the back-off is the entry itself."""
    p, k = entry.shape
    if commands > 1:
        return np.broadcast_to(entry[None, :, :], (p * commands, p, k))  # read-only view
    back = np.broadcast_to(entry[None, :, :], (p, p, k)).copy()
    idx = np.arange(p)
    back[idx, idx, :] = 0.0
    back /= back.sum(axis=1, keepdims=True)
    return back


def estimate_models(
    prev: np.ndarray,
    cur: np.ndarray,
    stay_resp: np.ndarray,
    occ_resp: np.ndarray,
    n_states: int,
    *,
    switch: float,
    weights: np.ndarray,
    trans_prior: float,
    entry_prior: float,
    neighbours: np.ndarray | None = None,
    nb_prior: float = 2.0,
    commands: int = 1,
    index: EMIndex | None = None,
    compiled: bool = True,
    follow: np.ndarray | None = None,
    work: EMWork | None = None,
    cells: np.ndarray | None = None,
) -> ContextModels:
    """M-step: smoothed models from (soft) assignments of the window's transitions.

    ``stay_resp[t, c]``: weight of transition t as a within-c move; ``occ_resp[t, c]``:
    weight of state cur[t] being in c. Rows back off to the context's occupancy, which
    backs off to the global occupancy, so sparse early windows stay well defined. With
    ``neighbours`` (R, m) rows first back off to their neighbours' pooled rows.
    ``index``: these transitions' :class:`EMIndex` (built with the same neighbours and
    commands); with it the compiled M-step runs (same bits). ``follow``: the succession
    matrix the models keep; it needs ``neighbours``, which tell a jump from a local move.
    ``work``: the fit's arrays (:class:`hsmc.core.em_work.EMWork`), the compiled step's
    scratch. ``cells``: sorted flat cells ``i * P + j``, the only ones of ``trans`` the
    caller reads (a held-out score's spans): with the compiled step in position mode,
    ``trans`` is exact there and undefined elsewhere, and lives in ``work`` when given.
    """
    if follow is not None and neighbours is None:
        raise ValueError("estimate_models: a succession matrix (follow) needs neighbours, "
                         "which tell a jump from a local move")
    w = np.asarray(weights, dtype=float)
    if index is not None and compiled and COMPILED and len(cur) > 0:
        priors = {"trans_prior": trans_prior, "entry_prior": entry_prior, "nb_prior": nb_prior}
        if cells is not None and commands == 1:  # a score's: only the cells it reads
            out = work.counts if work is not None else np.empty((n_states, n_states, len(w)))
            trans, entry = estimate_cells(index, stay_resp, occ_resp, cells, out, **priors)
        else:
            trans, entry = estimate_step(index, stay_resp, occ_resp, work=work, **priors)
        return ContextModels(trans=trans, entry=entry, weights=w / w.sum(),
                             switch=float(switch), commands=int(commands), follow=follow,
                             near=None if follow is None else neighbours)
    dest = _dest(cur, commands)
    counts, occ, glob = _counts(prev, dest, stay_resp, occ_resp, n_states, commands)
    entry = _entry(occ, glob, entry_prior)
    rows = counts.sum(axis=1, keepdims=True)
    back = _backoff(entry, commands)
    nb = neighbour_matrix(neighbours, n_states)
    if nb is not None:
        pooled = _pooled(counts, nb, commands)
        back = (pooled + nb_prior * back) / (pooled.sum(axis=1, keepdims=True) + nb_prior)
    if commands > 1:  # contexts as clones of one shared model (see _shared)
        shared = counts.sum(axis=2, keepdims=True)
        back = (shared + trans_prior * back) / (shared.sum(axis=1, keepdims=True) + trans_prior)
    trans = (counts + trans_prior * back) / (rows + trans_prior)
    return ContextModels(trans=trans, entry=entry, weights=w / w.sum(), switch=float(switch),
                         commands=int(commands), follow=follow,
                         near=None if follow is None else neighbours)


class EMIndex:
    """What every EM iteration over one set of transitions shares: each transition's
    (prev, cur) pair, row and landing state, the global occupancy and the neighbours'
    matrix. The sparse indicators of the numpy path (each leave-one-out count is then one
    sparse product) are built only when that path runs."""

    def __init__(self, prev: np.ndarray, cur: np.ndarray, n_states: int,
                 neighbours: np.ndarray | None = None, commands: int = 1) -> None:
        n = len(cur)
        cur = _dest(cur, commands)
        _, pair = np.unique(prev * n_states + cur, return_inverse=True)
        self.pair = pair.astype(np.int64)
        self.n_pairs = int(self.pair.max()) + 1 if n else 0
        self.prev = np.ascontiguousarray(prev, dtype=np.int64)
        self.cur = np.ascontiguousarray(cur, dtype=np.int64)  # the sensor state landed in
        glob = np.bincount(cur, minlength=n_states).astype(float) + 1.0
        self.glob = glob / glob.sum()
        self.n_states = n_states
        self.commands = commands
        self.neighbours = neighbours
        self.landing: np.ndarray | None = None  # (R, P), see landing_rows
        self.first_pair: np.ndarray | None = None  # (P + 1,), see pooling.row_pairs
        self.nb = neighbour_matrix(neighbours, n_states)
        self.pair_cell = np.zeros(self.n_pairs, dtype=np.int64)  # flat (prev, cur) cell
        self.pair_cell[self.pair] = self.prev * n_states + self.cur
        self.nb_arrays = neighbour_arrays(self.nb)
        self._sparse = None
        self.route = (None if neighbours is None or n == 0  # each transition's switch route
                      else jump_route(self.prev, self.cur, neighbours, commands))

    def _indicators(self):
        if self._sparse is None:
            import scipy.sparse as sp

            n = len(self.cur)
            cols, ones = np.arange(n), np.ones(n)
            self._sparse = (
                sp.csr_matrix((ones, (self.pair, cols)), shape=(self.n_pairs, n)),
                sp.csr_matrix((ones, (self.prev, cols)),
                              shape=(self.n_states * self.commands, n)),
                sp.csr_matrix((ones, (self.cur, cols)), shape=(self.n_states, n)),
            )
        return self._sparse

    @property
    def by_pair(self):
        return self._indicators()[0]

    @property
    def by_prev(self):
        return self._indicators()[1]

    @property
    def by_state(self):
        return self._indicators()[2]

    def pooled_counts(self, pair_sum: np.ndarray) -> np.ndarray:
        """(R, P, k) the window's soft counts pooled over each row's neighbours. Transition
        t sits in row prev[t], which is not its own neighbour, so pooling needs no
        leave-one-out."""
        p, k = self.n_states, pair_sum.shape[1]
        r = p * self.commands
        counts = np.zeros((r * p, k))
        counts[self.pair_cell] = pair_sum
        return _pooled(counts.reshape(r, p, k), self.nb, self.commands)

    def pooled_factor(self, pair_sum: np.ndarray, back: np.ndarray, nb_prior: float):
        """Back-off (T, k) through the neighbours' pooled rows."""
        pooled = self.pooled_counts(pair_sum)
        return ((pooled[self.prev, self.cur] + nb_prior * back)
                / (pooled.sum(axis=1)[self.prev] + nb_prior))


def _shared(pair_sum, rows, stay_resp, ix: EMIndex, back, prior: float) -> np.ndarray:
    """With commands, a context's row first backs off to the row of all contexts together
    (leave-one-out): contexts are clones of one shared model that differ only where their
    own data says so. A context then pays nothing for the states it shares with others
    (an arm that touches one object of three moves like the others everywhere else), so
    splitting the data among contexts no longer costs prediction where they agree."""
    tot = stay_resp.sum(1)
    g_ij = np.maximum(pair_sum.sum(1)[ix.pair] - tot, 0.0)[:, None]
    g_i = np.maximum(rows.sum(1)[ix.prev] - tot, 0.0)[:, None]
    return (g_ij + prior * back) / (g_i + prior)


def loo_factors(prev, cur, stay_resp, occ_resp, n_states, *, switch, weights,
                trans_prior, entry_prior, index: EMIndex | None = None, nb_prior: float = 2.0,
                compiled: bool = True, work: EMWork | None = None):
    """Stay/switch factors of each transition under models estimated from all the
    OTHER transitions (leave-one-out). EM with these cannot memorize: a context gains a
    transition only if the rest of its data predicts it, which also makes the
    log-likelihood an honest score for choosing the number of contexts. ``compiled``:
    the one-pass kernel of :mod:`hsmc.core.em_kernels` (same bits); False runs the numpy
    expression below, its reference. ``work``: the fit's arrays the kernel writes."""
    ix = index or EMIndex(prev, cur, n_states)
    cur = ix.cur
    glob = ix.glob
    if compiled and COMPILED and len(cur) > 0:  # the same sums in the same order
        return loo_step(ix, stay_resp, occ_resp, switch=switch, weights=weights,
                        trans_prior=trans_prior, entry_prior=entry_prior, nb_prior=nb_prior,
                        work=work)
    pair_sum = ix.by_pair @ stay_resp  # (pairs, k)
    rows = ix.by_prev @ stay_resp  # (P, k): within-context moves out of each state
    occ = ix.by_state @ occ_resp  # (P, k)
    occ_tot = occ.sum(0)
    n_ij = pair_sum[ix.pair] - stay_resp  # (T, k)
    n_i = rows[prev] - stay_resp
    o_j = occ[cur] - occ_resp
    o_tot = occ_tot[None, :] - occ_resp
    entry_j = (o_j + entry_prior * glob[cur][:, None]) / (o_tot + entry_prior)
    if ix.commands > 1:  # a row can land in its own sensor state
        back = entry_j
    else:
        entry_i = (occ[prev] + entry_prior * glob[prev][:, None]) / (occ_tot + entry_prior)
        back = entry_j / np.maximum(1.0 - entry_i, 1e-12)
    if ix.nb is not None:
        back = ix.pooled_factor(pair_sum, back, nb_prior)
    if ix.commands > 1:
        back = _shared(pair_sum, rows, stay_resp, ix, back, trans_prior)
    trans = (np.maximum(n_ij, 0.0) + trans_prior * back) / (np.maximum(n_i, 0.0) + trans_prior)
    if weights is None:  # a succession matrix says where the switch lands
        return (1.0 - switch) * trans, switch * entry_j
    w = np.asarray(weights, dtype=float)
    w = w / w.sum()
    return (1.0 - switch) * trans, switch * w * entry_j


def posteriors(models: ContextModels, prev: np.ndarray, cur: np.ndarray, alpha0=None):
    """E-step: smoothed posteriors (T, k), the within-context share of each, and the
    total log-likelihood (nats) of the window under the switching model."""
    return smooth(*models.factors(prev, cur), alpha0, routes=models.routes(prev, cur))


def smooth(stay: np.ndarray, sw: np.ndarray, alpha0=None, compiled: bool = True,
           routes=None):
    """Forward-backward over given factors: posteriors, stay shares, log-likelihood.
    ``compiled``: the normalization and shares in one pass (same bits). ``routes``: the
    succession the factors are of (:meth:`ContextModels.routes`)."""
    k = stay.shape[1]
    a0 = np.full(k, 1.0 / k) if alpha0 is None else alpha0
    alpha, logz = forward(stay, sw, a0, routes)
    beta = backward(stay, sw, routes)
    if routes is not None and len(alpha):
        step = posterior_follow if compiled and COMPILED else posterior_routed
        gamma, stay_share, _, ll, _, _ = step(alpha, logz, beta, a0, stay, sw, routes)
        return gamma, stay_share, float(ll)
    if compiled and COMPILED and len(alpha):
        gamma, stay_share, _, ll, _, _ = posterior_step(alpha, logz, beta, a0, stay, sw)
        return gamma, stay_share, float(ll)
    gamma = alpha * beta
    gamma /= gamma.sum(axis=1, keepdims=True)
    prior = np.vstack([a0[None, :], alpha[:-1]])
    s_part = stay * prior
    denom = s_part + sw
    stay_share = np.divide(s_part, denom, out=np.zeros_like(denom), where=denom > 0)
    return gamma, stay_share, float(logz.sum())


def fit_models(
    prev: np.ndarray,
    cur: np.ndarray,
    labels: np.ndarray,
    n_states: int,
    *,
    n_iter: int = 8,
    switch: float = 0.1,
    trans_prior: float = 1.0,
    entry_prior: float = 1.0,
    tol: float = 1e-4,
    neighbours: np.ndarray | None = None,
    commands: int = 1,
    index: EMIndex | None = None,
    compiled: bool = True,
    follow_mix: float | None = None,
    work: EMWork | None = None,
    landing_mix: float = 0.0,
    cells: np.ndarray | None = None,
) -> tuple[ContextModels, np.ndarray, float]:
    """EM for the sticky switching model, seeded by hard labels in 0..k-1 (-1 = unknown).

    Returns the models, the final smoothed posteriors and the log-likelihood per
    transition (nats). ``index``: the transitions' :class:`EMIndex` when the caller fits
    the same transitions several times (it depends on them, ``n_states``, ``neighbours``
    and ``commands`` only). ``compiled``: the kernels of :mod:`hsmc.core.em_kernels`
    (same bits); False runs numpy only, their reference. ``follow_mix``: learn a
    succession matrix for the jumps (:class:`ContextModels` ``follow``; needs
    ``neighbours``, which tell a jump from a local move) from the contexts'
    co-occurrence (:func:`together`), mixed with the flat weights by this share; None:
    the flat model. ``work``: the compiled iterations' arrays for ``k`` contexts
    (:class:`hsmc.core.em_work.EMWork`, e.g. leased from a job's pool; the returned
    posteriors are then its ``gamma``); None: new ones for this fit. ``landing_mix``: the
    share of a switch's landing at a jump that one chain's row from the state left decides
    (:func:`landing_factor`, ``LearnerConfig.switch_landing``); 0: by occupancy alone.
    ``cells``: the only cells of ``trans`` the caller reads (see :func:`estimate_models`;
    a held-out score's), so the closing M-step skips the others.
    """
    k = int(labels.max()) + 1
    resp = np.zeros((len(cur), k))
    known = labels >= 0
    resp[known, labels[known]] = 1.0
    resp[~known] = 1.0 / k
    stay_resp, occ = resp, resp
    weights = resp.sum(0) + 1.0
    priors = {"trans_prior": trans_prior, "entry_prior": entry_prior}
    ll_old = -np.inf
    ll = -np.inf
    if index is None:
        index = EMIndex(prev, cur, n_states, neighbours, commands)
    a0 = np.full(k, 1.0 / k)
    n = max(len(cur), 1)
    fast = compiled and COMPILED and len(cur) > 0
    if fast and work is None:  # every iteration writes the same arrays
        work = EMWork(index, k)
    land = (landing_rows(index, trans_prior, entry_prior)  # needs neighbours: jumps
            if landing_mix > 0 and len(cur) > 0 and index.route is not None else None)
    follow = route = None
    if follow_mix is not None and neighbours is not None and len(cur) > 0:
        route = (index.route if index.route is not None
                 else jump_route(index.prev, index.cur, neighbours, commands))
        follow = succession(together(resp), weights, follow_mix)
    for _ in range(n_iter):
        stay, sw = loo_factors(
            prev, cur, stay_resp, occ, n_states, switch=switch,
            weights=weights if follow is None else None,
            index=index, compiled=compiled, work=work, **priors,
        )
        if land is not None:  # a switch lands where the state left says, in part
            ent = _entry(occupancy(index.cur, occ, n_states), index.glob, entry_prior)
            sw *= landing_factor(land, land @ ent, index.prev, index.cur, landing_mix,
                                 index.route == JUMP)
        if follow is not None:  # the same steps, with the succession matrix
            routes = (follow_pair(weights, follow), route)
            if fast:  # the posterior step reads the forward pass's switch mixes
                alpha, logz, mix = forward_mixes(stay, sw, a0, routes, work.mix)
                gamma, _, stay_resp, ll, total, per_context = posterior_follow(
                    alpha, logz, backward(stay, sw, routes), a0, stay, sw, routes, mix, work)
            else:
                alpha, logz = forward(stay, sw, a0, routes)
                gamma, _, stay_resp, ll, total, per_context = posterior_routed(
                    alpha, logz, backward(stay, sw, routes), a0, stay, sw, routes)
            switched_sum, weights = total, per_context + 1.0
            follow = succession(together(gamma), weights, follow_mix)
        elif fast:  # smooth() and the updates below in two compiled calls, same bits
            alpha, logz = forward(stay, sw, a0)
            gamma, _, stay_resp, ll, total, per_context = posterior_step(
                alpha, logz, backward(stay, sw), a0, stay, sw, work)
            switched_sum, weights = total, per_context + 1.0
        else:
            gamma, share, ll = smooth(stay, sw, compiled=compiled)
            stay_resp = gamma * share
            switched = gamma * (1.0 - share)
            switched_sum, weights = switched.sum(), switched.sum(0) + 1.0
        ll /= n
        occ = gamma
        switch = float(np.clip(switched_sum / n, 1e-3, 0.5))
        if ll - ll_old < tol:
            break
        ll_old = ll
    models = estimate_models(
        prev, cur, stay_resp, occ, n_states, switch=switch, weights=weights,
        neighbours=neighbours, commands=commands, index=index, compiled=compiled,
        follow=follow, work=work, cells=cells, **priors
    )
    if land is not None:
        models = replace(models, landing=land, landing_mix=float(landing_mix),
                         near=neighbours if models.near is None else models.near)
    return models, occ, ll


def load_kernels() -> None:
    """Fit a tiny planted window once, so numba loads the job's compiled kernels now (and
    compiles them, about 10 s, the first time after an install) instead of when the first
    re-clustering is due while samples queue up behind it."""
    n, p = 64, 6
    states = np.arange(n + 1) % p
    nbrs = np.array([[(i + 1) % p, (i + 2) % p] for i in range(p)])
    for mix in (None, 0.1):
        models, _, _ = fit_models(states[:-1], states[1:], np.arange(n) // 32, p, n_iter=1,
                                  neighbours=nbrs, follow_mix=mix)
        fit_models(states[:-1], states[1:], np.arange(n) // 32, p, n_iter=1,  # a score's
                   neighbours=nbrs, follow_mix=mix, cells=np.array([1, p + 2]))
        # the tracker's per-sample filter (flat, or with the models' succession routes)
        filter_chain(models.trans, models.entry, models.weights, models.switch, states[:-1],
                     states[1:], models.weights, True, models.routes(states[:-1], states[1:]))
    smooth(np.ones((4, 2)), np.full((4, 2), 0.1))
