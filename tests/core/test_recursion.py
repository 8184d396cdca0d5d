import numpy as np
import pytest

from hsmc.core import recursion
from hsmc.core.recursion import backward, forward


def _naive(a, b, x0):
    x, xs, lz, bs = x0, [], [], []
    for t in range(len(a)):
        y = a[t] * x + b[t] * x.sum()
        lz.append(np.log(y.sum()))
        x = y / y.sum()
        xs.append(x)
    beta = np.ones(a.shape[1])
    bs = [beta / beta.sum()]
    for t in range(len(a) - 1, 0, -1):
        beta = a[t] * beta + (b[t] @ beta)
        beta = beta / beta.sum()
        bs.append(beta)
    return np.array(xs), np.array(lz), np.array(bs[::-1])


@pytest.mark.parametrize("n", [1, 5, 40, 333, 5000])
def test_blocked_recursions_match_the_plain_loop(n):
    rng = np.random.default_rng(n)
    a = rng.random((n, 5)) * 0.9
    b = rng.random((n, 5)) * 0.05
    x0 = np.full(5, 0.2)
    xs, lz, bs = _naive(a, b, x0)
    post, logz = forward(a, b, x0)
    np.testing.assert_allclose(post, xs, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(logz, lz, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(backward(a, b), bs, rtol=1e-9, atol=1e-13)


def test_zero_likelihood_raises():
    with pytest.raises(FloatingPointError):
        forward(np.zeros((3, 2)), np.zeros((3, 2)), np.array([0.5, 0.5]))


@pytest.mark.parametrize("n", [30, 2000])
def test_numpy_fallbacks_match_the_compiled_path(n):
    rng = np.random.default_rng(n)
    a, b = rng.random((n, 4)) * 0.9, rng.random((n, 4)) * 0.05
    d, x0 = np.ones_like(a), np.full(4, 0.25)
    ref, ref_z = recursion._run(a, b, d, x0)
    for impl in (recursion._loop, recursion._blocked):
        post, logz = impl(a, b, d, x0)
        np.testing.assert_allclose(post, ref, rtol=1e-10, atol=1e-13)
        np.testing.assert_allclose(logz, ref_z, rtol=1e-10, atol=1e-12)


def _switching_model(rng, p=12, k=4):
    trans = rng.random((p, p, k)) + 1e-3
    trans /= trans.sum(1, keepdims=True)
    entry = rng.random((p, k))
    entry /= entry.sum(0, keepdims=True)
    weights = rng.random(k)
    return trans, entry, weights / weights.sum(), 0.07


@pytest.mark.parametrize("n", [0, 1, 37, 3000])
def test_the_fused_filter_is_bit_identical_to_filtering_the_factors(n):
    """The learner's per-sample filter gathers the factors inside the compiled loop; it
    must give exactly the bits of forward() on ContextModels.factors (estimates are
    compared bit for bit across live, replayed and resumed runs)."""
    rng = np.random.default_rng(n)
    trans, entry, w, s = _switching_model(rng)
    prev, cur = rng.integers(0, 12, n), rng.integers(0, 12, n)
    x0 = np.full(4, 0.25)
    post, logz = recursion.filter_chain(trans, entry, w, s, prev, cur, x0)
    ref, ref_z = forward((1.0 - s) * trans[prev, cur], s * w * entry[cur], x0)
    if recursion.COMPILED:
        np.testing.assert_array_equal(post, ref)
        np.testing.assert_array_equal(logz, ref_z)
    again = recursion.filter_chain(trans, entry, w, s, prev, cur, x0)  # deterministic
    np.testing.assert_array_equal(again[0], post)
    np.testing.assert_array_equal(again[1], logz)
    slow, slow_z = recursion.filter_chain(trans, entry, w, s, prev, cur, x0, compiled=False)
    np.testing.assert_allclose(slow, post, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(slow_z, logz, rtol=1e-10, atol=1e-12)


def test_the_fused_filter_raises_on_zero_likelihood():
    trans, entry = np.zeros((2, 2, 2)), np.zeros((2, 2))
    with pytest.raises(FloatingPointError):
        recursion.filter_chain(trans, entry, np.array([0.5, 0.5]), 0.1, np.array([0]),
                               np.array([1]), np.array([0.5, 0.5]))


def test_the_compiled_recursions_release_the_gil():
    """The re-clustering job runs forward/backward in a thread beside the service's receive
    path: the kernels are compiled with nogil so that path is not held up meanwhile."""
    if not recursion.COMPILED:
        pytest.skip("numba not installed: numpy fallback")
    for kernel in (recursion._NB_LOOP, recursion._NB_CHAIN):
        assert kernel.targetoptions.get("nogil") is True


def _naive_follow(a, b, follows, route, x0):
    x, xs, lz = x0, [], []
    for t in range(len(a)):
        y = a[t] * x + b[t] * (x @ follows[route[t]])
        lz.append(np.log(y.sum()))
        x = y / y.sum()
        xs.append(x)
    beta = np.full(a.shape[1], 1.0 / a.shape[1])
    bs = [beta]
    for t in range(len(a) - 1, 0, -1):
        beta = a[t] * beta + follows[route[t]] @ (b[t] * beta)
        beta = beta / beta.sum()
        bs.append(beta)
    return np.array(xs), np.array(lz), np.array(bs[::-1])


@pytest.mark.parametrize("n", [1, 40, 3000])
def test_recursions_with_a_succession_matrix(n):
    """With succession matrices (transition t's switch out of c lands in c' with
    follows[route[t]][c, c']) the forward filter, the smoother and the fused per-sample
    filter follow the textbook recursion; the fused filter gives forward()'s bits, and
    its numpy path is that recursion too."""
    rng = np.random.default_rng(n)
    k = 4
    follows = np.stack([rng.dirichlet(np.ones(k), k) for _ in range(2)])
    route = rng.integers(0, 2, n)
    a, b = rng.random((n, k)) * 0.9, rng.random((n, k)) * 0.05
    x0 = np.full(k, 0.25)
    xs, lz, bs = _naive_follow(a, b, follows, route, x0)
    post, logz = forward(a, b, x0, (follows, route))
    np.testing.assert_allclose(post, xs, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(logz, lz, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(backward(a, b, (follows, route)), bs, rtol=1e-9, atol=1e-13)
    trans, entry, w, s = _switching_model(rng, k=k)
    prev, cur = rng.integers(0, 12, n), rng.integers(0, 12, n)
    routes = (follows, route)
    fused = recursion.filter_chain(trans, entry, w, s, prev, cur, x0, routes=routes)
    ref = forward((1.0 - s) * trans[prev, cur], s * entry[cur], x0, routes)
    slow = recursion.filter_chain(trans, entry, w, s, prev, cur, x0, compiled=False,
                                  routes=routes)
    for got, want, plain in zip(fused, ref, slow, strict=True):
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(plain, want)  # the numpy loop keeps the kernel's order


@pytest.mark.parametrize("n", [1, 7, 300])
def test_a_route_with_equal_rows_takes_the_rank_one_shortcut(n):
    """A local move's matrix has the flat weights in every row: x @ F = sum(x) w and
    F @ v = (w . v) 1. flat_rows finds such routes; with one, the recursions still follow
    the textbook recursion, and the compiled kernels and the numpy loops (which take the
    same shortcut) give the same bits."""
    rng = np.random.default_rng(10 + n)
    k = 5
    w = rng.dirichlet(np.ones(k))
    follows = np.stack([np.tile(w, (k, 1)), rng.dirichlet(np.ones(k), k)])
    assert recursion.flat_rows(follows).tolist() == [True, False]
    route = rng.integers(0, 2, n)
    a, b = rng.random((n, k)) * 0.9, rng.random((n, k)) * 0.05
    x0 = rng.dirichlet(np.ones(k))
    xs, lz, bs = _naive_follow(a, b, follows, route, x0)
    post, logz = forward(a, b, x0, (follows, route))
    beta = backward(a, b, (follows, route))
    np.testing.assert_allclose(post, xs, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(logz, lz, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(beta, bs, rtol=1e-9, atol=1e-13)
    plain = recursion._loop_follow(a, b, follows, route, x0)
    np.testing.assert_array_equal(plain[0], post)
    np.testing.assert_array_equal(plain[1], logz)
    np.testing.assert_array_equal(
        recursion._back_follow(a, b, follows, route, np.full(k, 1.0 / k)), beta)
