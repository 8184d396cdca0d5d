"""The M-step at a held-out score's cells is the dense M-step's, bit for bit, there; and a
job's held-out scores are the same as when every fit estimated every cell."""

import numpy as np
import pytest

from hsmc.core.cell_kernels import COMPILED, estimate_cells
from hsmc.core.contexts import EMIndex, estimate_models, fit_models
from hsmc.core.em_kernels import estimate_step

pytestmark = pytest.mark.skipif(not COMPILED, reason="the compiled kernels only")


def _window(rng, p, n):
    """A walk on a ring of ``p`` states with jumps: pairs repeat, as in a real window."""
    steps = rng.choice([1, 2, -1, 17], n, p=[0.45, 0.2, 0.3, 0.05])
    states = np.cumsum(np.concatenate([[0], steps])) % p
    return states[:-1], states[1:]


def _neighbours(p, m=6):
    return np.array([[(i + d) % p for d in (1, -1, 2, -2, 3, -3)[:m]] for i in range(p)])


@pytest.mark.parametrize("k", [1, 2, 6])
@pytest.mark.parametrize("with_nbrs", [False, True])
def test_the_cells_are_the_dense_m_steps_bits(k, with_nbrs):
    rng = np.random.default_rng(10 * k + with_nbrs)
    p, n = 40, 3000
    prev, cur = _window(rng, p, n)
    ix = EMIndex(prev, cur, p, _neighbours(p) if with_nbrs else None)
    stay = rng.dirichlet(np.ones(k), n) * rng.random((n, 1))
    occ = rng.dirichlet(np.ones(k), n)
    kw = dict(trans_prior=3.0, entry_prior=2.0, nb_prior=2.0)
    trans, entry = estimate_step(ix, stay, occ, **kw)
    test = rng.choice(n, 400, replace=False)
    cells = np.unique(prev[test] * p + cur[test])
    cells = np.union1d(cells, [3 * p + 3, p * p - 1])  # a self-cell and an unseen one
    out = np.full((p, p, k), np.nan)
    got, got_entry = estimate_cells(ix, stay, occ, cells, out, **kw)
    i, j = cells // p, cells % p
    np.testing.assert_array_equal(got[i, j], trans[i, j])
    np.testing.assert_array_equal(got_entry, entry)
    untouched = np.ones((p, p), bool)
    untouched[i, j] = False
    assert np.isnan(got[untouched]).all()  # nothing else written: a score reads the cells
    assert got is out


def test_a_fit_for_a_score_equals_the_full_fit_at_its_cells():
    """fit_models with ``cells``: the same posteriors, switch, weights and entry, and the
    dense trans at the cells; the numpy path ignores ``cells`` (its reference)."""
    rng = np.random.default_rng(3)
    p, n = 40, 4000
    prev, cur = _window(rng, p, n)
    labels = (np.arange(n) // 500) % 3
    nbrs = _neighbours(p)
    cells = np.unique(prev[::7] * p + cur[::7])
    kw = dict(n_iter=4, neighbours=nbrs, follow_mix=0.3, trans_prior=2.0)
    full, g_full, ll_full = fit_models(prev, cur, labels, p, **kw)
    part, g_part, ll_part = fit_models(prev, cur, labels, p, cells=cells, **kw)
    i, j = cells // p, cells % p
    np.testing.assert_array_equal(part.trans[i, j], full.trans[i, j])
    np.testing.assert_array_equal(part.entry, full.entry)
    np.testing.assert_array_equal(part.follow, full.follow)
    np.testing.assert_array_equal(g_part, g_full)
    assert (part.switch, ll_part) == (full.switch, ll_full)
    ref = estimate_models(prev, cur, g_full, g_full, p, switch=0.1, weights=np.ones(3),
                          trans_prior=2.0, entry_prior=1.0, neighbours=nbrs, compiled=False,
                          cells=cells)
    assert ref.trans.shape == (p, p, 3) and np.isfinite(ref.trans).all()


def test_commands_are_refused():
    rng = np.random.default_rng(0)
    prev, cur = rng.integers(0, 30, 500), rng.integers(0, 30, 500)
    ix = EMIndex(prev, cur, 10, None, commands=3)
    resp = rng.dirichlet(np.ones(2), 500)
    with pytest.raises(ValueError, match="position mode"):
        estimate_cells(ix, resp, resp, np.arange(5), np.empty((30, 10, 2)), trans_prior=1.0,
                       entry_prior=1.0, nb_prior=2.0)


def test_held_out_scores_are_unchanged_by_estimating_only_their_cells():
    """A Scorer's scores (which now estimate only the spans' cells) equal scores from
    fits that estimate every cell, for several labellings of a planted window."""
    from hsmc.core.config import LearnerConfig
    from hsmc.core.heldout import Scorer

    rng = np.random.default_rng(5)
    p, n = 40, 6000
    prev, cur = _window(rng, p, n)
    states = np.concatenate([prev, cur[-1:]])
    cfg = LearnerConfig()
    nbrs = _neighbours(p)
    fast = Scorer(states, p, cfg, nbrs)
    dense = Scorer(states, p, cfg, nbrs)
    dense.cells = None  # every fit estimates every cell
    for k in (1, 2, 4):
        labels = (np.arange(n) // 700) % k
        a, b = fast(labels), dense(labels)
        assert len(a) == len(fast.test) > 0
        np.testing.assert_array_equal(a, b)
