"""A re-clustering that a detected change triggered takes effect sooner than a scheduled
one (``change_apply_delay``, 1 000 transitions against ``apply_delay``'s 2 000): the world
has moved on, so a partition of the old world is not worth keeping for longer, and the
new configurations get contexts of their own that much sooner."""

import numpy as np
import pytest

from hsmc import Learner, LearnerConfig
from hsmc.evaluation import openworld
from hsmc.sim.wall import WallWorld, WorldConfig, parse_phases

APPEAR = "8000:0,1,2;12000:0-4"  # walls 3, 4 appear at sample 8 000


def _latency(seed: int, **options) -> int:
    """Samples from the new walls' appearance until both have a context of their own
    (its onset: the eval's ``detection_latency_max``); a large number if never."""
    cfg = WorldConfig(phases=parse_phases(APPEAR))
    c = WallWorld(cfg, seed=seed).step(20000)
    lr = Learner(LearnerConfig(**options))
    ctx = [lr.learn_many(c.motor[i:i + 100], c.sensor[i:i + 100]).contexts[:, 0]
           for i in range(0, 20000, 100)]
    lat = openworld.detection_latency(c.config, np.concatenate(ctx),
                                      start=int(cfg.phase_starts()[0]))
    return max(v if v is not None else 10**6 for v in lat.values())


@pytest.mark.parametrize("seed", [0, 1])
def test_new_walls_get_contexts_sooner(seed):
    # measured (seeds 0-3, the onset of a context of its own): 5 000 4 000 5 000 5 000
    # against 6 500 6 000 6 000 6 500 (a trailing window's confirmation reads 6 500 6 000
    # 6 500 6 000 against 8 500 8 000 8 000 8 500)
    # A quarter of the stream as the early delay (the former early_apply_share): with a
    # sixteenth, the change's job at ~9 500 transitions is due in 593 anyway
    early = {"early_apply_share": 0.25}
    fast = _latency(seed, **early)
    slow = _latency(seed, change_apply_delay=None, **early)  # waits apply_delay
    assert fast <= slow - 1000 and fast <= 5500, (fast, slow)
