"""The compiled leave-one-out factors are the numpy expression's, bit for bit, in every
variant the learner runs (position and command rows, with and without neighbours)."""

import numpy as np
import pytest

from hsmc.core.contexts import _Index, loo_factors


@pytest.mark.parametrize("commands", [1, 3])
@pytest.mark.parametrize("with_nbrs", [False, True])
def test_compiled_loo_factors_equal_numpy(commands, with_nbrs):
    rng = np.random.default_rng(commands + 2 * with_nbrs)
    p, k, n = 30, 4, 5000
    rows = p * commands
    prev = rng.integers(0, rows, n)
    cur = rng.integers(0, rows, n)
    nbrs = (np.array([rng.choice(np.delete(np.arange(p), i), 5, replace=False)
                      for i in range(p)]) if with_nbrs else None)
    resp = rng.dirichlet(np.ones(k), n)
    share = rng.random((n, 1))
    ix = _Index(prev, cur, p, nbrs, commands)
    kw = dict(switch=0.07, weights=rng.random(k) + 0.5, trans_prior=50.0, entry_prior=2.0,
              index=ix)
    fast = loo_factors(prev, cur, resp * share, resp, p, compiled=True, **kw)
    slow = loo_factors(prev, cur, resp * share, resp, p, compiled=False, **kw)
    for a, b in zip(fast, slow, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("k", [1, 3, 9])
def test_compiled_smoothing_equals_numpy(k):
    from hsmc.core.contexts import smooth

    rng = np.random.default_rng(k)
    n = 3000
    stay = rng.random((n, k)) * 0.9
    sw = rng.random((n, k)) * 0.01
    stay[5] = 0.0  # a transition only a switch explains: its within-context share is 0
    a0 = rng.dirichlet(np.ones(k))
    fast = smooth(stay, sw, a0, compiled=True)
    slow = smooth(stay, sw, a0, compiled=False)
    for a, b in zip(fast, slow, strict=True):
        np.testing.assert_array_equal(a, b)
