"""Held-out scoring of candidate partitions inside one re-clustering job.

A candidate labelling of the window's transitions seeds EM on the training part of the
window, and the fitted models are judged by how well they predict the held-out part:
contexts are worth having when they predict. One job scores many candidates on the same
window (each k, the contexts in effect, fresh contexts since a change, every clone
merge), so a :class:`Scorer` builds the split and the training transitions' count index
once, and a labelling scored twice (the chosen k's labels are compared again with the
contexts in effect) is looked up instead of fitted again.
"""

from __future__ import annotations

import numpy as np

from .config import LearnerConfig
from .contexts import ContextModels, EMIndex, fit_models
from .em_work import EMWork, WorkPool
from .recursion import filter_chain, forward
from .succession import jump_route

__all__ = ["Scorer", "dense", "fit_labels", "folds", "not_worse"]


def dense(labels: np.ndarray) -> np.ndarray:
    """Labels renumbered 0..k-1 in order (-1, unknown, stays -1)."""
    out = np.full(len(labels), -1, dtype=np.int64)
    ok = labels >= 0
    _, out[ok] = np.unique(labels[ok], return_inverse=True)
    return out


def fit_labels(prev, cur, labels, n_states: int, p: LearnerConfig, n_iter: int | None = None,
               nbrs: np.ndarray | None = None, index: EMIndex | None = None,
               work: EMWork | None = None, cells: np.ndarray | None = None):
    """EM of the switching model seeded by ``labels``, with the learner's priors
    (``work``: the fit's arrays, ``cells``: the only cells of ``trans`` read, see
    :func:`hsmc.core.contexts.fit_models`)."""
    return fit_models(prev, cur, labels, n_states, n_iter=n_iter or p.em_iter,
                      trans_prior=p.row_prior, entry_prior=p.entry_prior, neighbours=nbrs,
                      commands=p.commands, index=index, follow_mix=p.follow_mix, work=work,
                      landing_mix=p.switch_landing if p.commands == 1 else 0.0, cells=cells)


def folds(n: int, chunk: int = 250, budget: int | None = None,
          recent: int = 0) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Training indices and held-out spans of transitions 0..n-1: every fourth chunk of
    ``chunk`` transitions is held out. Interleaved, so data that is recent in the window
    (a context that appeared since the last change) is in the training part and in the
    held-out part alike, and a window that spans a change is judged on both sides of it.

    ``budget``: at most about this many transitions are read (a window longer than that
    keeps evenly spaced blocks of four chunks, and every block of its last ``recent``
    transitions, those since a detected change, up to half the budget): a candidate's
    score costs in proportion to what it reads, and a few thousand transitions per
    context already tell contexts apart, while a context that appeared since a change
    keeps all the evidence it has."""
    chunk = max(1, min(chunk, n // 8 or 1))
    size = 4 * chunk
    starts = list(range(0, n, size))
    if budget is not None and n > budget:
        room = max(budget // size, 2)
        dense_from = n - min(max(recent, 0), budget // 2)
        new = [a for a in starts if a + size > dense_from]
        old = [a for a in starts if a + size <= dense_from]
        take = max(room - len(new), 1)
        if take < len(old):
            old = [old[(i * len(old)) // take] for i in range(take)]
        starts = old + new
    train = [np.arange(a, min(a + 3 * chunk, n)) for a in starts]
    test = [(a + 3 * chunk, min(a + size, n)) for a in starts if a + 3 * chunk < n]
    return np.concatenate(train) if train else np.zeros(0, np.int64), test


def not_worse(new: np.ndarray, ref: np.ndarray) -> bool:
    """One-standard-error rule on paired per-transition log-likelihoods."""
    diff = ref - new
    return bool(diff.mean() <= diff.std() / np.sqrt(max(len(diff), 1)))


def _spans_loglik(models: ContextModels, prev, dest, spans, route) -> np.ndarray:
    """Per-transition predictive log-likelihood of each held-out span, the filter
    restarted from a uniform belief at the start of every span. ``route``: the window's
    switch routes (the same for every candidate of a job), used with a succession."""
    k = models.n_contexts
    x0 = np.full(k, 1.0 / k)
    routed = models.follow is not None
    if models.landing is not None:  # the switch's landing depends on the state left
        rows = dest * models.commands  # factors() reads the row-level index back to dest
        out = [forward(*models.factors(prev[a:b], rows[a:b],
                                       None if route is None else route[a:b]), x0,
                       (models.follows, route[a:b]) if routed else None)[1]
               for a, b in spans]
        return np.concatenate(out) if out else np.zeros(0)
    out = [filter_chain(models.trans, models.entry, models.weights, models.switch,
                        prev[a:b], dest[a:b], x0,
                        routes=(models.follows, route[a:b]) if routed else None)[1]
           for a, b in spans]
    return np.concatenate(out) if out else np.zeros(0)


class Scorer:
    """Held-out log-likelihoods (per held-out transition) of labellings of one window's
    transitions: models fitted on the training part (see :func:`folds`), seeded by the
    labels of its transitions, then filtered over each held-out span. ``recent``: the
    transitions since a detected change, at the end (all read, within the learner's
    ``score_budget``, which counts per row of a state: with commands, whose rows are
    (state, command) pairs and see a fraction of the data each, it is that many times
    larger)."""

    def __init__(self, states: np.ndarray, n_states: int, p: LearnerConfig,
                 neighbours: np.ndarray | None = None, recent: int | None = None) -> None:
        self.prev, self.cur = states[:-1], states[1:]
        self.n_states, self.p, self.neighbours = n_states, p, neighbours
        self.dest = self.cur // p.commands if p.commands > 1 else self.cur
        budget = None if p.score_budget is None else p.score_budget * p.commands
        self.train, self.spans = folds(len(self.cur), budget=budget, recent=recent or 0)
        self.test = (np.concatenate([np.arange(a, b) for a, b in self.spans]) if self.spans
                     else np.zeros(0, np.int64))  # the held-out transitions, in score order
        # the model cells the spans read: a fit for a score estimates these alone
        self.cells = (np.unique(self.prev[self.test] * n_states + self.dest[self.test])
                      if p.commands == 1 else None)
        self._index: EMIndex | None = None
        self._memo: dict[bytes, np.ndarray] = {}
        self._work = WorkPool()  # the fits' arrays, reused fit after fit
        self._route = (None if neighbours is None or p.follow_mix is None
                       else jump_route(self.prev, self.dest, neighbours, p.commands))

    def __call__(self, labels: np.ndarray) -> np.ndarray:
        """Scores (H,) of ``labels`` (T,), one per held-out transition (``self.test``)."""
        lab = dense(labels[self.train])
        if lab.max() < 0:
            return np.full(len(self.test), -np.inf)
        key = lab.tobytes()
        if key not in self._memo:
            self._memo[key] = self._score(lab)
        return self._memo[key]

    def _score(self, lab: np.ndarray) -> np.ndarray:
        prev, cur, train, p = self.prev, self.cur, self.train, self.p
        index = self._index  # read once: scores may run in threads (a race builds it twice)
        if index is None:
            index = self._index = EMIndex(prev[train], cur[train], self.n_states,
                                          self.neighbours, p.commands)
        with self._work.lease(index, int(lab.max()) + 1) as work:  # (posteriors unused)
            models, _, _ = fit_labels(prev[train], cur[train], lab, self.n_states, p,
                                      n_iter=p.em_iter_search, nbrs=self.neighbours,
                                      index=index, work=work, cells=self.cells)
            # read inside the lease: the models' rows live in the workspace
            return _spans_loglik(models, prev, self.dest, self.spans, self._route)
