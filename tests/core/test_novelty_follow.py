"""The novelty distance follows the vocabulary's own spacing (``novelty_follow``): when a
world needs more prototypes than there are, regions stop trading them; when the world
left a region, the warm-up's spacing comes back, so returning walls get prototypes."""

import numpy as np
import pytest

from hsmc import Learner, LearnerConfig
from hsmc.evaluation.metrics import adjusted_rand
from hsmc.sim.wall import WallWorld, WorldConfig, parse_phases

# 80 prototypes: three walls fit, five need more at the warm-up's spacing. The vocabulary
# on its own, with the flat switch weights (the measured ARIs below are theirs; with the
# succession matrix the returned walls of RETURN, seeds 0-5, last 4 000 samples: 0.868
# 0.856 0.521 0.560 0.948 0.921 against 0.777 0.965 0.625 0.557 0.940 0.939 flat)
SMALL = dict(window=6000, recluster_every=3000, first_recluster=1000, n_prototypes=80,
             follow_mix=None, moved_usage="one", reread_window=False)
# (the first version's vocabulary, where regions trade prototypes: with moved prototypes
# at the median usage they stop trading without the spacing, tests/core/test_moved_usage.py)
APPEAR = "6000:0,1,2;14000:0-4"
RETURN = "6000:0,1;10000:2,3;8000:0,1"


def _run(phases: str, seed: int, follow: float, steps: int):
    c = WallWorld(WorldConfig(phases=parse_phases(phases)), seed=seed).step(steps)
    lr = Learner(LearnerConfig(**SMALL, novelty_follow=follow))
    out, moved = [], {}
    for i in range(0, steps, 100):
        out.append(lr.learn_many(c.motor[i:i + 100], c.sensor[i:i + 100]).contexts[:, 0])
        moved[i + 100] = lr.protos.moved
    t = slice(steps - 4000, steps)
    ari = adjusted_rand(c.config[t], np.concatenate(out)[t])
    late = moved[steps] - moved[steps - 8000]  # prototype moves in the last 8 000 samples
    return lr, ari, late


def test_regions_that_trade_prototypes_stop_trading():
    # measured: moves 1 (131 without), reach 1.86 typical, ARI 0.962 (0.873 without)
    lr, ari, late = _run(APPEAR, 0, 0.05, 20000)
    _, ari0, late0 = _run(APPEAR, 0, 0.0, 20000)
    p = lr.protos.sensor
    assert late <= 10 and late0 >= 50, (late, late0)
    assert p.reach > 1.3 * p.typical
    assert ari >= 0.93 and ari >= ari0 + 0.05, (ari, ari0)


def test_a_world_that_left_a_region_keeps_the_warmup_spacing():
    # measured: reach 1.01 typical at the end, ARI of the returned walls 0.970 (0.682 without)
    lr, ari, _ = _run(RETURN, 1, 0.05, 24000)
    _, ari0, _ = _run(RETURN, 1, 0.0, 24000)
    p = lr.protos.sensor
    assert p.reach < 1.1 * p.typical
    assert ari >= 0.9 and ari >= ari0, (ari, ari0)


def test_resume_while_the_spacing_follows():
    c = WallWorld(WorldConfig(phases=parse_phases(APPEAR)), seed=0).step(12000)
    cfg = LearnerConfig(**SMALL)
    ref = Learner(cfg)
    a = [ref.learn_many(c.motor[i:i + 100], c.sensor[i:i + 100]) for i in range(0, 12000, 100)]
    lr = Learner(cfg)
    for i in range(0, 7000, 100):  # in the middle of the new walls' moves
        lr.learn_many(c.motor[i:i + 100], c.sensor[i:i + 100])
    assert lr.protos.sensor.reach != lr.protos.typical  # the spacing is on the move
    lr = Learner.from_snapshot(lr.snapshot())
    b = [lr.learn_many(c.motor[i:i + 100], c.sensor[i:i + 100]) for i in range(7000, 12000, 100)]
    for x, y in zip(a[70:], b, strict=True):
        assert np.array_equal(x.contexts, y.contexts)
        assert np.array_equal(x.posterior, y.posterior)
    assert lr.protos.sensor.reach == ref.protos.sensor.reach


def test_a_damaged_spacing_is_refused_and_an_old_snapshot_loads():
    c = WallWorld(WorldConfig(phases=parse_phases(APPEAR)), seed=0).step(3000)
    lr = Learner(LearnerConfig(**SMALL))
    lr.learn_many(c.motor, c.sensor)
    state = lr.state_dict()
    for bad in (0.0, -1.0, np.nan):
        broken = dict(state)
        broken["protos.reach"] = np.array([bad])
        with pytest.raises(ValueError, match="protos.reach"):
            Learner.from_state(broken)
    old = {k: v for k, v in state.items() if k != "protos.reach"}
    again = Learner.from_state(old)  # before this field: the warm-up's typical distance
    assert again.protos.sensor.reach == again.protos.typical
