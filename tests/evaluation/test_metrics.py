import numpy as np
import pytest
from sklearn.metrics import adjusted_rand_score

from hsmc.evaluation.metrics import adjusted_rand, eta_squared, switch_latency


def test_ari_matches_sklearn():
    rng = np.random.default_rng(0)
    for _ in range(5):
        a, b = rng.integers(0, 4, 300), rng.integers(0, 6, 300)
        assert adjusted_rand(a, b) == pytest.approx(adjusted_rand_score(a, b))
    a = rng.integers(0, 4, 300)
    assert adjusted_rand(a, (a + 1) % 4) == pytest.approx(1.0)


def test_eta_squared():
    d = np.r_[np.full(50, 1.0), np.full(50, 3.0)]
    assert eta_squared(np.r_[np.zeros(50), np.ones(50)], d) == pytest.approx(1.0)
    assert eta_squared(np.zeros(100), d) == pytest.approx(0.0)


def test_switch_latency_counts_steps_to_the_estimate_change():
    truth = np.array([0, 0, 0, 1, 1, 1, 1, 2, 2, 2])
    pred = np.array([5, 5, 5, 5, 7, 7, 7, 7, 7, 9])
    assert switch_latency(truth, pred) == pytest.approx(1.5)
