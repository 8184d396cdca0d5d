import numpy as np
import scipy.sparse as sp

from hsmc.core.spectral import spectral_partition
from hsmc.evaluation.metrics import adjusted_rand


def planted(n_blocks, size, p_in=0.9, degree=10, seed=0):
    """Directed count graph: each node sends ``degree`` edges, a share p_in inside its block."""
    rng = np.random.default_rng(seed)
    n = n_blocks * size
    truth = np.repeat(np.arange(n_blocks), size)
    src = np.repeat(np.arange(n), degree)
    inside = rng.random(len(src)) < p_in
    same = truth[src] * size + rng.integers(0, size, len(src))
    dst = np.where(inside, same, rng.integers(0, n, len(src)))
    return sp.csr_matrix((np.ones(len(src)), (src, dst)), shape=(n, n)), truth


def test_planted_partition_recovered_with_k_given():
    g, truth = planted(8, 100)
    labels, emb = spectral_partition(g, 8, seed=0)
    assert adjusted_rand(truth, labels) > 0.98
    assert emb.values[0] > emb.values[-1]


def test_eigengap_finds_the_number_of_blocks():
    g, truth = planted(6, 120, p_in=0.95)
    labels, _ = spectral_partition(g, None, k_max=12, seed=1)
    assert len(np.unique(labels)) == 6
    assert adjusted_rand(truth, labels) > 0.98


def test_deterministic_for_a_seed():
    g, _ = planted(5, 80, p_in=0.7, seed=4)
    a, _ = spectral_partition(g, 5, seed=3)
    b, _ = spectral_partition(g, 5, seed=3)
    np.testing.assert_array_equal(a, b)


