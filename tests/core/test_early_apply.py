"""Early in a stream a job takes effect ``early_apply_share`` of the transitions so far
after its trigger (a sixteenth by default, a quarter before): the anytime partitions,
fitted to more of the data, reach the samples sooner. Old snapshots keep the quarter (and
the whole k search: config fields added since the snapshot format keep their old values)."""

import numpy as np
import pytest

from hsmc import Learner, LearnerConfig
from hsmc.evaluation import openworld
from hsmc.events import RECLUSTER
from hsmc.sim.wall import WallWorld, preset

STEPS = 6000


def _run(seed: int, **options):
    chunk = WallWorld(preset("translate-rotate-3x2"), seed=seed).step(STEPS)
    lr = Learner(LearnerConfig(**options))
    ests, events = [], []
    for i in range(0, STEPS, 100):
        ests.append(lr.learn_many(chunk.motor[i:i + 100], chunk.sensor[i:i + 100]))
        events += [e for e in lr.pop_events() if e["kind"] == RECLUSTER]
    top = np.vstack([e.contexts for e in ests])[:, -1]
    return chunk, top, events, lr


def test_an_early_job_takes_effect_a_share_of_the_stream_after_its_trigger():
    for share, first in ((0.0625, 1000 + 62), (0.25, 1000 + 250)):
        *_, events, _ = _run(0, early_apply_share=share)
        assert events[0]["transition"] == first, (share, events[0])
        # the second job (trigger 2 000) too
        assert events[1]["transition"] == 2000 + int(2000 * share), (share, events[1])


def test_the_block_after_the_warm_up_is_scored_under_a_later_partition():
    # measured, 3x2, ARI on samples [4 000, 6 000]: seeds 2, 3 0.894 0.887 with a
    # sixteenth against 0.852 0.854 with a quarter (5 seeds: median 0.911 against 0.894)
    got = {}
    for share in (0.0625, 0.25):
        block = []
        for seed in (2, 3):
            chunk, top, *_ = _run(seed, early_apply_share=share)
            block.append(openworld.ari_curve(chunk.config, top)[2])
        got[share] = float(np.mean(block))
    assert got[0.0625] >= 0.875 and got[0.25] <= 0.865, got


def test_a_snapshot_without_the_share_resumes_with_a_quarter():
    *_, lr = _run(0)
    state = lr.state_dict()
    del state["meta"]["config"]["early_apply_share"]
    assert Learner.from_state(state).config.early_apply_share == 0.25


@pytest.mark.parametrize("bad", [0, -0.1, 1.5, float("nan")])
def test_a_share_outside_zero_to_one_is_refused(bad):
    with pytest.raises(ValueError, match="early_apply_share"):
        LearnerConfig(early_apply_share=bad)


def test_a_snapshot_from_before_narrow_searches_resumes_with_the_whole_search():
    *_, lr = _run(0)
    state = lr.state_dict()
    del state["meta"]["config"]["narrow_search"]
    assert Learner.from_state(state).config.narrow_search is False
