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
