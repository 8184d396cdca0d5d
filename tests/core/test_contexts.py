"""Per-context models: the likelihood factors, the M-step's smoothing, leave-one-out
factors, forward-backward against brute-force enumeration, and EM on a two-context chain."""

import itertools

import numpy as np
import pytest

from hsmc.core.contexts import ContextModels, estimate_models, fit_models, loo_factors, smooth


def test_factors_are_stay_and_switch_likelihoods():
    trans = np.zeros((3, 3, 2))
    trans[0, 1] = [0.5, 0.2]
    trans[1, 2] = [0.25, 0.9]
    entry = np.array([[0.2, 0.1], [0.3, 0.6], [0.5, 0.3]])
    m = ContextModels(trans, entry, np.array([0.4, 0.6]), switch=0.1)
    stay, sw = m.factors(np.array([0, 1]), np.array([1, 2]))
    np.testing.assert_allclose(stay, [[0.45, 0.18], [0.225, 0.81]])
    np.testing.assert_allclose(sw, [[0.1 * 0.4 * 0.3, 0.1 * 0.6 * 0.6],
                                    [0.1 * 0.4 * 0.5, 0.1 * 0.6 * 0.3]])
    assert (m.n_contexts, m.n_states) == (2, 3)


def test_m_step_counts_and_backs_off_to_the_occupancy():
    prev = np.array([0, 1, 0, 1, 2])
    cur = np.array([1, 0, 1, 2, 0])
    resp = np.zeros((5, 2))
    resp[:3, 0] = 1.0
    resp[3:, 1] = 1.0
    m = estimate_models(prev, cur, resp, resp, 3, switch=0.2, weights=np.array([1.0, 3.0]),
                        trans_prior=2.0, entry_prior=2.0)
    np.testing.assert_allclose(m.trans.sum(1), 1.0)  # rows are distributions
    np.testing.assert_allclose(m.entry.sum(0), 1.0)
    np.testing.assert_allclose(m.weights, [0.25, 0.75])
    glob = (np.bincount(cur, minlength=3) + 1.0) / 8.0
    occ0 = np.bincount(cur[:3], minlength=3)  # context 0 lands on 1, 0, 1
    entry0 = (occ0 + 2.0 * glob) / (3 + 2.0)
    np.testing.assert_allclose(m.entry[:, 0], entry0)
    back = entry0[1] / (1.0 - entry0[0])  # P(1 | 0) backs off to entry without state 0
    np.testing.assert_allclose(m.trans[0, 1, 0], (2 + 2.0 * back) / (2 + 2.0))


def test_leave_one_out_factors_do_not_let_a_transition_vote_for_itself():
    rng = np.random.default_rng(0)
    prev = rng.integers(0, 6, 200)
    cur = (prev + rng.integers(1, 5, 200)) % 6
    prev[17], cur[17] = 2, 1  # the only transition 2 -> 1
    assert np.sum((prev == 2) & (cur == 1)) == 1
    resp = rng.dirichlet([1.0, 1.0], 200)
    resp[17] = [1.0, 0.0]
    flipped = resp.copy()
    flipped[17] = [0.0, 1.0]  # transition 17 now claims the other context
    kw = dict(switch=0.1, weights=np.array([1.0, 1.0]), trans_prior=2.0, entry_prior=2.0)
    loo = [loo_factors(prev, cur, r, r, 6, **kw)[0][17] for r in (resp, flipped)]
    full = [estimate_models(prev, cur, r, r, 6, **kw).factors(prev, cur)[0][17]
            for r in (resp, flipped)]
    # with its own count a context would gain the transition it claims ...
    assert full[0][0] > 2 * full[1][0] and full[1][1] > 2 * full[0][1]
    # ... left out, its likelihood under either context hardly moves (only through the
    # shared occupancy normalizer)
    np.testing.assert_allclose(loo[0], loo[1], rtol=1e-2)


def test_forward_backward_equals_enumerating_every_context_path():
    rng = np.random.default_rng(3)
    t, k = 5, 2
    stay, sw = rng.random((t, k)), 0.3 * rng.random((t, k))
    a0 = np.array([0.3, 0.7])
    gamma, _, loglik = smooth(stay, sw, a0)
    weight = np.zeros((t, k))
    total = 0.0
    for c0 in range(k):
        for path in itertools.product(range(k), repeat=t):
            w, last = a0[c0], c0
            for i, c in enumerate(path):
                w *= (stay[i, c] if c == last else 0.0) + sw[i, c]
                last = c
            total += w
            weight[np.arange(t), path] += w
    np.testing.assert_allclose(gamma, weight / total, rtol=1e-10)
    assert loglik == pytest.approx(np.log(total), rel=1e-12)


def test_em_recovers_two_planted_contexts():
    rng = np.random.default_rng(5)
    n_states, t = 8, 4000
    # context 0 walks up among states 0-4, context 1 walks down among 3-7 (they overlap)
    ctx = np.zeros(t, dtype=np.int64)
    for i in range(1, t):
        ctx[i] = ctx[i - 1] if rng.random() > 0.02 else 1 - ctx[i - 1]
    states = np.zeros(t + 1, dtype=np.int64)
    for i in range(t):
        lo, step = (0, 1) if ctx[i] == 0 else (3, -1)
        s = states[i]
        if lo <= s <= lo + 4:  # a cycle through the context's five states
            states[i + 1] = lo + (s - lo + step) % 5
        else:  # the world switched: land anywhere in the new context
            states[i + 1] = lo + rng.integers(0, 5)
        if states[i + 1] == s:
            states[i + 1] = lo + (s - lo + 2) % 5
    noisy = np.where(rng.random(t) < 0.3, rng.integers(0, 2, t), ctx)
    models, gamma, ll = fit_models(states[:-1], states[1:], noisy, n_states, n_iter=10,
                                   trans_prior=2.0, entry_prior=2.0)
    est = gamma.argmax(1)
    agree = max(np.mean(est == ctx), np.mean(est != ctx))
    assert agree > 0.97, agree
    assert models.switch < 0.1 and np.isfinite(ll)
