"""A planted world the issue does not name: the wall (translate5) whose range reading
drops out to its cap now and then, as a laser range finder returns its maximum range
when a reading is lost. 3 % of the readings are 50 m; the walls are 1-3 m away.

The plain mean and standard deviation let the dropouts set the range's spread (8.3
instead of 1.05), so the range -- the only channel that tells the walls apart -- is
squashed eightfold and the prototypes spend their resolution on the motor: ari_top
0.856 / 0.884 / 0.907 on seeds 0-2 (30 000 steps; the default, ``robust_scale=False``).
With the robust scale (``LearnerConfig(robust_scale=True)``, hsmc/core/scaling.py) the
dropouts are clipped at 5 spreads, do not widen the spread, and the range keeps the spread
of the clean world: 0.979 / 0.974 / 0.974."""

import numpy as np
import pytest

from hsmc import LearnerConfig
from hsmc.core.learner import Learner
from hsmc.evaluation.metrics import adjusted_rand
from hsmc.sim import WallWorld, preset

STEPS = 30000


def dropout_world(seed, share=0.03, cap=50.0):
    c = WallWorld(preset("translate5"), seed=seed).step(STEPS)
    sensor = c.sensor.copy()
    lost = np.random.default_rng(1000 + seed).random(STEPS) < share
    sensor[lost, 0] = cap
    return c.motor, sensor, c.config


@pytest.mark.parametrize("seed", [0, 1])
def test_range_dropouts_do_not_squash_the_range(seed):
    motor, sensor, truth = dropout_world(seed)
    lr = Learner(LearnerConfig(robust_scale=True))
    ests = [lr.learn_many(motor[i : i + 100], sensor[i : i + 100])
            for i in range(0, STEPS, 100)]
    top = np.vstack([e.contexts for e in ests])[STEPS // 2 :, -1]
    ari = adjusted_rand(truth[STEPS // 2 :], top)
    assert ari >= 0.94, ari  # measured 0.979 / 0.974; the plain moments: 0.856 / 0.884
    clean = sensor[sensor[:, 0] < 50.0, 0].std()
    assert abs(lr.protos.scale[1] / clean - 1.0) < 0.1  # plain: 8x the clean spread
