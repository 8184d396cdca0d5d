"""k-means++ in O(k n) gives scipy's O(k² n) seeds and k-means bit for bit
(:mod:`hsmc.core.seeding`), so the discretizer's warm-up, the command-mode segments and
the baselines keep every estimate."""

import warnings

import numpy as np
import pytest
from scipy.cluster.vq import kmeans2

from hsmc.core.seeding import kmeans, kmeans_pp, lloyd


def _worlds():
    """(data, k): the warm-up's shape, duplicates and ties, one dimension, many
    dimensions (scipy's distance products go through BLAS from five features on), k of
    one and k as large as the distinct rows."""
    rng = np.random.default_rng(7)
    yield rng.standard_normal((1000, 2)), 150
    yield np.round(rng.standard_normal((800, 3)), 1), 150  # ties, repeated rows
    yield rng.standard_normal((600, 8)), 40
    yield rng.standard_normal(300), 12  # 1-D, as kmeans2 takes it
    yield rng.standard_normal((50, 2)), 1
    yield rng.standard_normal((20, 2)), 20


@pytest.mark.parametrize("case", range(6))
@pytest.mark.parametrize("seed", [0, 3])
def test_the_same_bits_as_scipy(case, seed):
    data, k = list(_worlds())[case]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # empty clusters warn in both
        ref_c, ref_l = kmeans2(data, k, minit="++", seed=seed, iter=20)
        got_c, got_l = kmeans(data, k, seed=seed, n_iter=20)
    np.testing.assert_array_equal(got_c, ref_c)
    np.testing.assert_array_equal(got_l, ref_l)


def test_seeds_are_spread_rows_of_the_data():
    # three tight clusters far apart: k-means++ puts one seed in each for every seed
    # tried (a uniform draw of three rows misses a cluster 7 times in 9)
    rng = np.random.default_rng(0)
    centres = np.array([[0.0, 0.0], [100.0, 0.0], [0.0, 100.0]])
    data = np.vstack([c + rng.standard_normal((200, 2)) for c in centres])
    for seed in range(10):
        seeds = kmeans_pp(data, 3, seed)
        assert all((data == s).all(1).any() for s in seeds)  # each seed is a sample
        nearest = np.argmin(((seeds[:, None] - centres[None]) ** 2).sum(-1), 1)
        assert sorted(nearest) == [0, 1, 2]
    np.testing.assert_array_equal(kmeans_pp(data, 3, 4), kmeans_pp(data, 3, 4))


def test_kmeans_stopped_at_repeated_labels_equals_twenty_iterations():
    """lloyd (the k-means of njw_labels and of kmeans) stops once its labels repeat; that
    is a fixed point, so the centroids and labels are kmeans2's after all twenty
    iterations, bit for bit."""
    rng = np.random.default_rng(0)
    for _ in range(40):
        k, n = int(rng.integers(2, 12)), int(rng.integers(50, 2000))
        v = rng.standard_normal((n, k))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        start = v[rng.choice(n, k, replace=False)]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ref = kmeans2(v, start, minit="matrix", iter=20)
            got = lloyd(v, start, 20)
        np.testing.assert_array_equal(got[0], ref[0])
        np.testing.assert_array_equal(got[1], ref[1])
