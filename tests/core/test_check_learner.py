"""``hsmc.checks.check_learner`` over several configurations and every world preset:
determinism, batching invariance, snapshot exactness, bad input, input not mutated."""

import numpy as np
import pytest

from hsmc import LearnerConfig
from hsmc.checks import check_learner
from hsmc.sim import PRESETS, WallWorld, preset

STEPS = 6000
# short streams: re-clusterings early and often, so every check sees several partitions
SHORT = dict(n_prototypes=60, warmup=400, first_recluster=1500, recluster_every=2000,
             apply_delay=300)


def stream(name="translate5", seed=0, three_d=False):
    c = WallWorld(preset(name), seed=seed).step(STEPS)
    sensor = np.hstack([c.sensor, c.sensor**2]) if three_d else c.sensor
    return c.motor, sensor


@pytest.mark.parametrize("name, config, three_d", [
    ("defaults", LearnerConfig(first_recluster=1500, apply_delay=300), False),
    ("short", LearnerConfig(**SHORT), False),
    ("fixed k", LearnerConfig(**SHORT, k=3), False),
    ("three levels", LearnerConfig(**SHORT, n_levels=3), False),
    ("3-D samples", LearnerConfig(**SHORT), True),
    ("parsimony", LearnerConfig(**SHORT, parsimony=True, k_max=8), False),
    ("steady re-fits", LearnerConfig(**{**SHORT, "window": 2500}), False),
])
def test_configs(name, config, three_d):
    check_learner(config, *stream(seed=1, three_d=three_d))


@pytest.mark.parametrize("world", sorted(set(PRESETS) - {"translate5"}))
def test_worlds(world):
    check_learner(LearnerConfig(**SHORT), *stream(world, seed=2))


@pytest.mark.parametrize("world", ["rooms", "arm"])
def test_command_worlds(world):
    """Command mode (two prototype sets, action-conditioned rows, segment seeds) keeps
    every property, through novel prototypes and change-triggered re-clusterings."""
    from hsmc.sim import make_world

    c = make_world(world, seed=3).step(STEPS)
    check_learner(LearnerConfig(**SHORT, motor="command", n_commands=4), c.motor, c.sensor)


def test_a_broken_property_is_caught(monkeypatch):
    """The suite can fail: a learner whose estimates depend on the batching is reported."""
    from hsmc.core import learner as learner_mod

    real = learner_mod.Learner.learn_many

    def sloppy(self, motor, sensor):
        est = real(self, motor, sensor)
        est.surprise[:1] += 1e-3 * (len(motor) % 7)  # depends on the batch size
        return est

    monkeypatch.setattr(learner_mod.Learner, "learn_many", sloppy)
    with pytest.raises(AssertionError, match="surprise"):
        check_learner(LearnerConfig(**SHORT, k=3), *stream())


def test_a_vocabulary_that_moves():
    """Walls that go away and others that appear: novel prototypes that settle and the
    window re-read with the new vocabulary keep every property (the first version's rules
    too)."""
    from hsmc.sim.wall import WorldConfig, parse_phases

    cfg = WorldConfig(distances=(1.0, 1.5, 2.5, 3.0), phases=parse_phases("1500:0,1;4500:2,3"))
    c = WallWorld(cfg, seed=0).step(STEPS)
    for settle, reread in ((30, True), (0, False)):
        check_learner(LearnerConfig(**SHORT, settle=settle, reread_window=reread),
                      c.motor, c.sensor)
