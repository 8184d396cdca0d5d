"""The learner's compiled bookkeeping kernels give exactly the numpy reference's values."""

import numpy as np
import pytest

from hsmc.core import kernels


@pytest.mark.parametrize("seed", range(4))
def test_shift_counts_is_add_at(seed):
    rng = np.random.default_rng(seed)
    base = rng.integers(0, 50, (12, 4)).astype(float)  # rows x destination states
    drop, chain = rng.integers(0, 12, int(rng.integers(0, 30))), rng.integers(0, 12, 40)
    args = (drop[:-1], drop[1:] % 4, chain[:-1], chain[1:] % 4)
    a, b = base.copy(), base.copy()
    kernels.shift_counts(a, *args)
    kernels.shift_counts(b, *args, compiled=False)
    np.testing.assert_array_equal(a, b)
    ref = base.copy()
    np.add.at(ref, (chain[:-1], chain[1:] % 4), 1.0)
    np.add.at(ref, (drop[:-1], drop[1:] % 4), -1.0)
    np.testing.assert_array_equal(a, ref)


@pytest.mark.parametrize("seed", range(8))
def test_cusum_matches_numpy_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    lp = -rng.gamma(2.0, 2.5, int(rng.integers(1, 400)))
    start = float(rng.uniform(0, 5)) if seed % 2 else 0.0
    threshold = [1e9, 30.0, 0.5, 200.0][seed % 4]
    level, hit = kernels.cusum(start, lp, 4.0, 0.5, threshold)
    ref_level, ref_hit = kernels.cusum(start, lp, 4.0, 0.5, threshold, compiled=False)
    assert hit == ref_hit
    if hit < 0:  # the level carried to the next block must keep its bits
        assert level == ref_level
    assert kernels.cusum(start, lp, 4.0, 0.5, threshold) == (level, hit)  # deterministic


@pytest.mark.parametrize("compiled", [True, False])
def test_cusum_does_not_depend_on_how_the_stream_is_cut(compiled):
    """The level carried between batches is Page's recursion step by step, so cutting
    the surprise into batches anywhere gives the same bits (a snapshot after grouped
    messages equals one after single ones) and the textbook max(0, S + step)."""
    rng = np.random.default_rng(5)
    lp = -rng.gamma(2.0, 2.5, 3000)
    whole, hit = kernels.cusum(0.0, lp, 4.0, 0.5, 1e9, compiled=compiled)
    assert hit < 0
    level, i = 0.0, 0
    while i < len(lp):
        k = int(rng.integers(1, 50))
        level, _ = kernels.cusum(level, lp[i:i + k], 4.0, 0.5, 1e9, compiled=compiled)
        i += k
    assert level == whole
    ref = 0.0
    for x in lp:
        ref = max(0.0, ref + ((-x - 4.0) - 0.5))
    assert whole == ref and whole > 0.0


def _protos(rng, n=200, p=30, d=3):
    x = rng.normal(size=(n, d)) * 3.0
    centers = rng.normal(size=(p, d)) * 3.0
    states = rng.integers(0, p, n)
    mean, scale = x.mean(0), x.std(0)
    return x, states, centers, rng.random(p) * 50 + 1, rng.random(p) * 20, mean, scale


@pytest.mark.parametrize("seed", range(4))
def test_block_update_is_the_numpy_step_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    x, states, centers, counts, usage, mean, scale = _protos(rng)
    scaled = (centers - mean) / scale
    outs = []
    for compiled in (True, False):
        c, n, u = centers.copy(), counts.copy(), usage.copy()
        m, _ = kernels.block_update(x, states, c, n, u, 40.0, 0.99, mean, scale, scaled,
                                    0.0, compiled=compiled)
        outs.append((m, c, n, u))
    for a, b in zip(*outs, strict=True):
        np.testing.assert_array_equal(a, b)


def test_block_update_screen_is_certain_only_when_no_sample_is_novel():
    rng = np.random.default_rng(9)
    x, states, centers, counts, usage, mean, scale = _protos(rng)
    scaled = (centers - mean) / scale
    dist = np.sqrt((((x - mean) / scale - scaled[states]) ** 2).sum(1))
    for limit, novel in ((dist.max() * 1.01, False), (dist.max() * 0.99, True)):
        _, calm = kernels.block_update(x, states, centers.copy(), counts.copy(),
                                       usage.copy(), 40.0, 0.99, mean, scale, scaled,
                                       limit * limit)
        assert calm is (not novel) or not kernels.COMPILED
