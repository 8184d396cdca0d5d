"""Evaluation metrics: agreement with the ground truth and prediction cost in bits."""

from __future__ import annotations

import numpy as np
from scipy.special import comb

__all__ = ["adjusted_rand", "eta_squared", "switch_latency", "reference_bits",
           "label_trained_filter", "filter_oracle_bits", "filter_oracle", "carried_ari"]


def adjusted_rand(truth: np.ndarray, pred: np.ndarray) -> float:
    """Adjusted Rand index of two labelings (1 = identical partitions, ~0 = chance)."""
    _, t = np.unique(truth, return_inverse=True)
    _, p = np.unique(pred, return_inverse=True)
    table = np.zeros((t.max() + 1, p.max() + 1))
    np.add.at(table, (t, p), 1)
    n = len(t)
    sum_ij = comb(table, 2).sum()
    sum_a, sum_b = comb(table.sum(1), 2).sum(), comb(table.sum(0), 2).sum()
    expected = sum_a * sum_b / comb(n, 2)
    top = 0.5 * (sum_a + sum_b) - expected
    return 1.0 if top == 0 else float((sum_ij - expected) / top)


def eta_squared(labels: np.ndarray, value: np.ndarray) -> float:
    """Share of the variance of ``value`` explained by the grouping ``labels``."""
    total = ((value - value.mean()) ** 2).sum()
    if total == 0:
        return 1.0
    _, g = np.unique(labels, return_inverse=True)
    n = np.bincount(g)
    means = np.bincount(g, value) / n
    within = ((value - means[g]) ** 2).sum()
    return float(1.0 - within / total)


def switch_latency(truth: np.ndarray, pred: np.ndarray) -> float:
    """Median steps from a true configuration change to the next change of the estimate
    (before the following true change; changes never followed are left out)."""
    changes = np.flatnonzero(truth[1:] != truth[:-1]) + 1
    moves = np.flatnonzero(pred[1:] != pred[:-1]) + 1
    if len(changes) == 0 or len(moves) == 0:
        return float("nan")
    nxt = np.searchsorted(moves, changes)
    ok = nxt < len(moves)
    lat = moves[nxt[ok]] - changes[ok]
    limit = np.r_[changes[1:], len(truth)][ok] - changes[ok]
    lat = lat[lat < limit]
    return float(np.median(lat)) if len(lat) else float("nan")


def _model_bits(states, labels, train, test, n_states, prior=2.0, commands=1) -> float:
    """Bits per step of a next-state model per label, fitted on ``train`` steps and
    scored on ``test`` steps: a duplicate rate plus P(next | current, label) backed off to
    the label's occupancy (the same smoothing as the learner's context models). With
    ``commands`` > 1 states are (sensor state, command) rows and what is predicted is the
    next sensor state, as the learner does."""
    prev, cur, lab = states[:-1], states[1:], labels[1:]
    moved = prev != cur
    dest = cur // commands
    tr, te = train[1:], test[1:]
    p_dup = (np.sum(~moved & tr) + 1.0) / (np.sum(tr) + 2.0)
    k = int(lab.max()) + 1
    m = tr & moved
    counts = np.zeros((k, n_states * commands, n_states))
    np.add.at(counts, (lab[m], prev[m], dest[m]), 1.0)
    occ = counts.sum(1) + 1.0  # (k, P) landing counts
    occ /= occ.sum(1, keepdims=True)
    rows = counts.sum(2)
    e = te & moved
    pl, pp, pc = lab[e], prev[e], dest[e]
    back = occ[pl, pc] if commands > 1 else occ[pl, pc] / (1.0 - occ[pl, pp])
    p = (counts[pl, pp, pc] + prior * back) / (rows[pl, pp] + prior)
    bits = np.full(int(te.sum()), -np.log2(p_dup))
    bits[moved[te]] = -np.log2(1.0 - p_dup) - np.log2(p)
    return float(bits.mean())


def reference_bits(states, config, n_states, half, commands=1) -> tuple[float, float]:
    """(marginal, oracle) bits per step over steps >= half: a model without contexts,
    and one told the true configuration; both fitted on the steps before half."""
    idx = np.arange(len(states))
    train, test = idx < half, idx >= half
    zeros = np.zeros(len(states), dtype=np.int64)
    _, cfg = np.unique(config, return_inverse=True)
    return (_model_bits(states, zeros, train, test, n_states, commands=commands),
            _model_bits(states, cfg, train, test, n_states, commands=commands))


def label_trained_filter(states, config, n_states, half, trans_prior=2.0, entry_prior=2.0,
                         neighbours=None, commands=1):
    """The learner's model class (sticky switching filter) with per-context models
    estimated from the TRUE labels of the steps before ``half``, run causally over the
    transitions (duplicates dropped) from ``half`` on. Returns (posterior (T, k), log2
    predictive probabilities (T,), the sample index each transition ends at (T,), the
    number of training transitions)."""
    from ..core.contexts import estimate_models
    from ..core.tracker import track

    moved = np.r_[True, states[1:] != states[:-1]]
    idx = np.flatnonzero(moved)
    seq, lab = states[idx], np.unique(config, return_inverse=True)[1][idx]
    k = int(lab.max()) + 1
    n_tr = int(np.searchsorted(idx, half))
    prev, cur, lc = seq[:-1], seq[1:], lab[1:]
    stay = (lc == lab[:-1])[: n_tr - 1]
    onehot = np.eye(k)[lc[: n_tr - 1]]
    models = estimate_models(
        prev[: n_tr - 1], cur[: n_tr - 1], onehot * stay[:, None], onehot, n_states,
        switch=float(1.0 - stay.mean()), weights=onehot[~stay].sum(0) + 1.0,
        trans_prior=trans_prior, entry_prior=entry_prior, neighbours=neighbours,
        commands=commands,
    )
    post, lp, _ = track(models, np.full(k, 1.0 / k), prev[n_tr - 1 :], cur[n_tr - 1 :])
    return post, lp, idx[n_tr:], n_tr


def filter_oracle_bits(states, config, n_states, half, trans_prior=2.0, entry_prior=2.0,
                       neighbours=None, commands=1):
    """Bits per step over steps >= half of the label-trained filter
    (:func:`label_trained_filter`): the ceiling for a causal learner, which, unlike a
    model told the configuration at every step, must pay to notice each switch."""
    return filter_oracle(states, config, n_states, half, trans_prior, entry_prior,
                         neighbours, commands)[0]


def filter_oracle(states, config, n_states, half, trans_prior=2.0, entry_prior=2.0,
                  neighbours=None, commands=1) -> tuple[float, float]:
    """(bits per step, per-sample ARI) over steps >= half of one label-trained filter run
    on the learner's OWN states. The ARI is the ceiling of the learning part alone (the
    states are given), where ``ceiling_ari_top`` is the ceiling on a fixed yardstick of
    joint-vector prototypes."""
    post, lp, ends, n_tr = label_trained_filter(states, config, n_states, half, trans_prior,
                                                entry_prior, neighbours, commands)
    p_dup = (half - n_tr + 1.0) / (half + 2.0)
    n_test = len(states) - half
    n_moves = len(lp)
    total = -(lp.sum() + n_moves * np.log2(1 - p_dup)) - (n_test - n_moves) * np.log2(p_dup)
    return float(total / n_test), carried_ari(post, ends, np.asarray(config), half)


def carried_ari(post: np.ndarray, ends: np.ndarray, truth: np.ndarray, half: int) -> float:
    """Per-sample ARI over samples >= half of a filter's argmax context (``post`` per
    transition, ``ends`` the sample each transition ends at): each sample carries the
    estimate of the last transition ending at or before it."""
    best = np.argmax(post, axis=1)
    at = np.searchsorted(ends, np.arange(half, len(truth)), side="right") - 1
    return adjusted_rand(truth[half:], best[np.maximum(at, 0)])
