"""The compiled leave-one-out factors are the numpy expression's, bit for bit, in every
variant the learner runs (position and command rows, with and without neighbours)."""

import numpy as np
import pytest

from hsmc.core.contexts import EMIndex, loo_factors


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
    ix = EMIndex(prev, cur, p, nbrs, commands)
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


def _planted(rng, p, commands, n, k):
    rows = p * commands
    prev = rng.integers(0, rows, n)
    cur = rng.integers(0, rows, n)
    labels = (np.arange(n) // 400) % k
    labels[::97] = -1  # unknown seeds: uniform responsibilities
    return prev, cur, labels


@pytest.mark.parametrize("commands", [1, 3])
@pytest.mark.parametrize("with_nbrs", [False, True])
@pytest.mark.parametrize("k", [1, 3, 9])
def test_compiled_em_fit_equals_numpy(commands, with_nbrs, k):
    """A whole EM fit (leave-one-out factors, smoothing, the responsibilities' update and
    the final M-step, every sum included) gives numpy's bits: the learner's estimates do
    not depend on whether numba is installed."""
    from hsmc.core.contexts import fit_models

    rng = np.random.default_rng(10 * k + 2 * commands + with_nbrs)
    p, n = 25, 4000
    prev, cur, labels = _planted(rng, p, commands, n, k)
    nbrs = (np.array([rng.choice(np.delete(np.arange(p), i), 4, replace=False)
                      for i in range(p)]) if with_nbrs else None)
    kw = dict(n_iter=4, trans_prior=3.0, entry_prior=1.5, neighbours=nbrs, commands=commands)
    fast = fit_models(prev, cur, labels, p, compiled=True, **kw)
    slow = fit_models(prev, cur, labels, p, compiled=False, **kw)
    for name in ("trans", "entry", "weights"):
        np.testing.assert_array_equal(getattr(fast[0], name), getattr(slow[0], name))
    assert fast[0].switch == slow[0].switch
    np.testing.assert_array_equal(fast[1], slow[1])
    assert fast[2] == slow[2]


def test_the_compiled_em_kernels_release_the_gil():
    """The re-clustering job runs in a thread beside the service's receive path."""
    from hsmc.core import em_kernels

    if not em_kernels.COMPILED:
        pytest.skip("numba not installed: numpy fallback")
    for kernel in (em_kernels._k_loo_step, em_kernels._k_posterior,
                   em_kernels._k_estimate_step):
        assert kernel.targetoptions.get("nogil") is True


@pytest.mark.parametrize("commands", [1, 3])
@pytest.mark.parametrize("k", [1, 3, 9])
def test_compiled_em_fit_with_a_succession_matrix_equals_numpy(commands, k):
    """The fit with a learnt succession matrix (where a switch out of each context lands)
    gives numpy's bits too, the matrix included."""
    from hsmc.core.contexts import fit_models

    rng = np.random.default_rng(7 * k + commands)
    p, n = 25, 4000
    prev, cur, labels = _planted(rng, p, commands, n, k)
    nbrs = np.array([rng.choice(np.delete(np.arange(p), i), 4, replace=False)
                     for i in range(p)])
    kw = dict(n_iter=4, trans_prior=3.0, entry_prior=1.5, neighbours=nbrs, commands=commands,
              follow_mix=0.1)
    fast = fit_models(prev, cur, labels, p, compiled=True, **kw)
    slow = fit_models(prev, cur, labels, p, compiled=False, **kw)
    for name in ("trans", "entry", "weights", "follow"):
        np.testing.assert_array_equal(getattr(fast[0], name), getattr(slow[0], name))
    np.testing.assert_allclose(fast[0].follow.sum(1), 1.0, rtol=1e-12)
    assert fast[0].switch == slow[0].switch
    np.testing.assert_array_equal(fast[1], slow[1])
    assert fast[2] == slow[2]
