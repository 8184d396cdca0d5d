"""The feature scale (hsmc/core/scaling.py): well-behaved channels keep the plain moments
bit for bit; a rare flag and a spiking channel cost a bounded number of spreads; the
statistics survive a snapshot."""

import numpy as np

from hsmc.core.prototypes import Prototypes
from hsmc.core.scaling import CLIP, SHRINK, FeatureScale

G = 1.0 - 100 / 30000  # the learner's per-block decay (block 100, window 30 000)


def blocks(x, n=100):
    return [x[i : i + n] for i in range(0, len(x), n)]


def run(x, warm=1000):
    """A FeatureScale fed as the learner feeds it: warm-up, then blocks."""
    f = FeatureScale(G)
    f.fit(x[:warm])
    for b in blocks(x[warm:]):
        f.update(b, f.winsorize(b))
    return f


def test_bounded_channels_keep_the_plain_moments_bit_for_bit():
    rng = np.random.default_rng(0)
    n = 20000
    x = np.column_stack([rng.uniform(-1, 1, n), (rng.random(n) < 0.3).astype(float),
                         rng.normal(5, 2, n).clip(-1, 11)])  # a 3-sigma bounded Gaussian
    f = run(x)
    assert f.winsorize(x) is x  # nothing is ever clipped: no copy either
    plain = FeatureScale(G, clip=0.0, shrink=0.0)
    plain.fit(x[:1000])
    for b in blocks(x[1000:]):
        plain.update(b, b)
    np.testing.assert_array_equal(f.scale, plain.scale)
    np.testing.assert_array_equal(f.mean, plain.mean)


def flip_cost(f):
    """Spreads between a flag's 0 and its 1, as the prototypes see them."""
    z = (f.winsorize(np.array([[0.0], [1.0]])) - f.mean) / f.scale
    return float(z[1, 0] - z[0, 0])


def test_a_rare_flag_costs_a_bounded_number_of_spreads_and_never_collapses():
    rng = np.random.default_rng(1)
    for share in (0.02, 0.005, 0.001):
        flag = (rng.random((30000, 1)) < share).astype(float)
        f = run(flag)
        plain = 1.0 / flag.std()  # what the plain moments make a flip cost: 7 to 32
        assert flip_cost(f) <= CLIP + 1.0 < plain, (share, flip_cost(f), plain)
        assert f.scale[0] >= flag.std() / SHRINK * 0.5  # the floor holds it off zero
    # the flag goes quiet for 20 windows: the plain spread decays to ~0 (a flip would cost
    # 1 / sqrt(share) * 1e4 and more), the robust one keeps the flip at CLIP + 1 at most
    quiet = np.vstack([flag[:5000], np.zeros((600000, 1))])
    f = run(quiet)
    assert np.isfinite(f.scale).all() and 1.0 <= flip_cost(f) <= CLIP + 1.0


def test_spikes_do_not_set_the_spread():
    rng = np.random.default_rng(2)
    n = 30000
    x = rng.normal(0, 1, (n, 1))
    spikes = rng.random(n) < 0.02
    x[spikes, 0] = 100.0  # a range that drops out to its cap
    f = run(x)
    assert x.std() > 13  # the plain spread: the bulk squashed 14-fold
    assert 0.95 <= f.scale[0] < 1.1  # the bulk's; winsorized squares would give 1.4
    z = (f.winsorize(x) - f.mean) / f.scale
    assert np.abs(z).max() <= CLIP + 1e-9  # a spike costs CLIP spreads at most


def test_warmup_winsorizes_to_its_fixed_point():
    rng = np.random.default_rng(3)
    x = rng.normal(0, 1, (1000, 1))
    x[::50] = 100.0  # 2 % spikes in the warm-up itself
    f = FeatureScale(G)
    z = f.fit(x)
    assert 0.9 <= f.scale[0] < 1.1 and z.max() <= f.hi[0] + 1e-9


def test_prototypes_snapshot_carries_both_moments_and_old_snapshots_load():
    rng = np.random.default_rng(4)
    x = np.column_stack([rng.normal(0, 1, 3000), (rng.random(3000) < 0.01).astype(float)])
    x[::40, 0] = 60.0
    p = Prototypes(12, seed=0, scale_decay=G)
    p.fit_warmup(x[:1000])
    for b in blocks(x[1000:2000]):
        p.update(b, p.classify(b))
    d = p.state_dict()
    assert not np.array_equal(d["stat"], d["stat_raw"])  # samples were clipped
    q = Prototypes(12, seed=0, scale_decay=G)
    q.load_state(d)
    for b in blocks(x[2000:]):  # resume: the same states and scale, bit for bit
        s = p.classify(b)
        np.testing.assert_array_equal(s, q.classify(b))
        p.update(b, s)
        q.update(b, s)
    np.testing.assert_array_equal(p.scale, q.scale)
    np.testing.assert_array_equal(p.centers, q.centers)
    old = {k: v for k, v in d.items() if k in ("centers", "counts", "usage", "stat", "growth")}
    r = Prototypes(12, seed=0, scale_decay=G)
    r.load_state(old)
    assert np.isfinite(r.scale).all() and r.classify(x[:10]).shape == (10,)


def test_a_level_that_moves_is_followed_not_clipped():
    """A channel that jumps 20 spreads (a farther wall) fills whole blocks: they count as
    they came, so within a few blocks the new level is inside the limits again."""
    rng = np.random.default_rng(5)
    x = np.vstack([rng.normal(0, 1, (5000, 1)), rng.normal(20, 1, (3000, 1))])
    f = FeatureScale(G)
    f.fit(x[:1000])
    late = []
    for i, b in enumerate(blocks(x[1000:])):
        z = f.winsorize(b)
        if i >= 40:  # blocks of the new level
            late.append(float((z != b).mean()))
        f.update(b, z)
    assert late[0] > 0.5  # the first block of the new level is clipped
    assert max(late[5:]) == 0.0  # five blocks later none is


def test_iid_spikes_are_not_taken_for_a_level():
    rng = np.random.default_rng(6)
    x = rng.normal(0, 1, (30000, 1))
    x[rng.random(30000) < 0.02, 0] = 100.0  # 2 %: a block has more than 10 once in 4 000
    f = run(x)
    assert f.scale[0] < 1.1  # the plain spread: 14
