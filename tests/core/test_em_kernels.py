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


@pytest.mark.parametrize("k", [1, 4])
def test_the_posterior_step_reads_the_forward_passes_mixes_bit_for_bit(k):
    """The EM's posterior step takes each step's switch mix (alpha[t-1] @ F_t) from the
    forward pass instead of computing it again, into a fit's workspace: the same bits as
    computing it, and as numpy."""
    from hsmc.core import recursion
    from hsmc.core.contexts import EMIndex
    from hsmc.core.em_kernels import COMPILED, posterior_follow
    from hsmc.core.em_work import EMWork
    from hsmc.core.succession import posterior_routed

    if not COMPILED:
        pytest.skip("numba not installed: numpy fallback")
    rng = np.random.default_rng(k)
    n = 3000
    stay, sw = rng.random((n, k)) * 0.9, rng.random((n, k)) * 0.01
    follows = np.stack([np.broadcast_to(rng.dirichlet(np.ones(k)), (k, k)),
                        rng.dirichlet(np.ones(k), k)])
    routes, a0 = (follows, rng.integers(0, 2, n)), np.full(k, 1.0 / k)
    alpha, logz, mix = recursion.forward_mixes(stay, sw, a0, routes)
    plain = recursion.forward(stay, sw, a0, routes)
    assert alpha.tobytes() == plain[0].tobytes() and logz.tobytes() == plain[1].tobytes()
    beta = recursion.backward(stay, sw, routes)
    work = EMWork(EMIndex(np.zeros(n, np.int64), np.ones(n, np.int64), 2), k)
    got = posterior_follow(alpha, logz, beta, a0, stay, sw, routes, mix, work)
    assert got[0] is work.gamma and got[2] is work.stay_resp
    for ref in (posterior_follow(alpha, logz, beta, a0, stay, sw, routes),
                posterior_routed(alpha, logz, beta, a0, stay, sw, routes)):
        for a, b in zip(got, ref, strict=True):
            assert np.asarray(a).tobytes() == np.asarray(b).tobytes()


def test_fits_that_reuse_one_pools_arrays_give_fresh_fits_bits():
    """A job's held-out fits write into arrays leased from one pool (grown when a fit
    has more contexts, then reused by smaller ones): each fit's models are those of a
    fit with new arrays, whatever came before it."""
    from hsmc.core.contexts import EMIndex, fit_models
    from hsmc.core.em_work import WorkPool

    rng = np.random.default_rng(5)
    p, n = 25, 4000
    nbrs = np.array([rng.choice(np.delete(np.arange(p), i), 4, replace=False)
                     for i in range(p)])
    pool = WorkPool()
    for k, mix in ((3, 0.1), (9, None), (1, 0.1), (9, 0.1), (3, None)):
        prev, cur, labels = _planted(rng, p, 1, n, k)
        ix = EMIndex(prev, cur, p, nbrs)
        kw = dict(n_iter=3, trans_prior=3.0, entry_prior=1.5, neighbours=nbrs, index=ix,
                  follow_mix=mix)
        fresh = fit_models(prev, cur, labels, p, **kw)
        with pool.lease(ix, k) as work:
            leased = fit_models(prev, cur, labels, p, work=work, **kw)
            assert leased[1] is work.gamma
            np.testing.assert_array_equal(leased[1], fresh[1])
        for name in ("trans", "entry", "weights"):
            np.testing.assert_array_equal(getattr(leased[0], name), getattr(fresh[0], name))
        assert leased[0].switch == fresh[0].switch and leased[2] == fresh[2]
