"""Change channels: a declared rate channel's change since the previous sample joins the
sensor state, so the law a torque obeys (an acceleration, far below what prototypes spread
over the velocity's range resolve) gets a resolution of its own.

The planted case is gymnasium's pendulum, whose mass shows only in how theta-dot answers a
torque: declaring theta-dot lifts the learner from failing to finding the three masses.
The rest: the new columns keep the learner batch-invariant and snapshot-exact, and bad
declarations get one clear error."""

import numpy as np
import pytest

from hsmc import LearnerConfig
from hsmc.core.discretizer import sensor_changes
from hsmc.core.learner import Learner
from hsmc.core.state_check import validate_state
from hsmc.evaluation.metrics import adjusted_rand


def run(cfg, motor, sensor, batch=100):
    lr = Learner(cfg)
    ests = [lr.learn_many(motor[i:i + batch], sensor[i:i + batch])
            for i in range(0, len(motor), batch)]
    return lr, ests


def test_declared_rate_channel_finds_the_pendulum_masses():
    pytest.importorskip("gymnasium")
    from hsmc.sim import make_world

    steps = 24000
    world = make_world("pendulum", seed=2)
    assert world.change_channels == (2,)
    c = world.step(steps)
    got = {}
    for ch in ((), world.change_channels):
        lr, ests = run(LearnerConfig(motor="command", change_channels=ch), c.motor, c.sensor)
        top = np.vstack([e.contexts for e in ests])[steps // 2:, -1]
        got[ch] = adjusted_rand(c.config[steps // 2:], top)
    # measured: 0.785 with theta-dot declared (3 contexts), 0.121 without (2 contexts)
    assert got[(2,)] >= 0.6
    assert got[(2,)] - got[()] >= 0.3


def test_changes_do_not_depend_on_how_the_stream_is_cut():
    rng = np.random.default_rng(0)
    s = rng.normal(size=(50, 3))
    whole, _ = sensor_changes(s, (0, 2), None)
    a, last = sensor_changes(s[:17], (0, 2), None)
    b, _ = sensor_changes(s[17:], (0, 2), last)
    np.testing.assert_array_equal(np.vstack([a, b]), whole)
    np.testing.assert_array_equal(whole[0], 0.0)  # the first sample has no previous one
    np.testing.assert_allclose(whole[1:], np.diff(s[:, [0, 2]], axis=0))


def test_resume_with_change_channels_gives_the_same_estimates():
    """Cut mid-stream (batches of 37, a snapshot, batches of 100): the same states and
    contexts as one run. The last sample's rate travels in the snapshot; without it the
    first change after the resume is 0 and a state differs (checked: 1 state, 2 context
    estimates on this stream)."""
    pytest.importorskip("gymnasium")
    from hsmc.sim import make_world

    c = make_world("pendulum", seed=2).step(9000)
    motor, sensor = c.motor, c.sensor
    n, cut = len(motor), 4350
    cfg = LearnerConfig(motor="command", first_recluster=1500, apply_delay=600,
                        change_channels=(2,))
    _, ref = run(cfg, motor, sensor)
    lr, first = run(cfg, motor[:cut], sensor[:cut], batch=37)
    state = lr.state_dict()
    validate_state(state, cfg)
    again = Learner.from_snapshot(lr.snapshot())
    rest = [again.learn_many(motor[i:i + 100], sensor[i:i + 100]) for i in range(cut, n, 100)]
    np.testing.assert_array_equal(np.concatenate([e.states for e in first + rest]),
                                  np.concatenate([e.states for e in ref]))
    np.testing.assert_array_equal(np.vstack([e.contexts for e in first + rest]),
                                  np.vstack([e.contexts for e in ref]))
    assert lr.protos.centers.shape[1] == 4  # three sensor channels and one change
    bad = dict(state)
    bad["last_rates"] = np.zeros(3)
    with pytest.raises(ValueError, match="last_rates"):
        validate_state(bad, cfg)


def test_bad_declarations_get_one_clear_error():
    with pytest.raises(ValueError, match="change_channels must be a list of distinct"):
        LearnerConfig(change_channels=[1, 1])
    with pytest.raises(ValueError, match="change_channels"):
        LearnerConfig(change_channels=[-1])
    assert LearnerConfig.from_items(["change_channels=[2]"]).change_channels == (2,)
    lr = Learner(LearnerConfig(change_channels=(5,)))
    with pytest.raises(ValueError, match="change_channels: channel 5 but the sensor has 3"):
        lr.learn_many(np.zeros((10, 1)), np.zeros((10, 3)))
    assert lr.n_samples == 0 and lr.dims is None  # nothing changed: the caller may retry
