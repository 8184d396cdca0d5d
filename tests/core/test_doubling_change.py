"""A change detected while the schedule still doubles (``doubling_end``) is reported and
brings its job as before, but that job is a plain full search: no look at fresh contexts
for the transitions since the change, which early on were mostly false alarms."""

from __future__ import annotations

import pytest

from hsmc import Learner, LearnerConfig
from hsmc.core.learner import doubling_end
from hsmc.sim import WallWorld, WorldConfig, preset
from hsmc.sim.wall import parse_phases

from .resume import assert_resume_exact


@pytest.mark.parametrize(("cfg", "end"), [
    ({}, 8000),  # 1 000, 2 000, 4 000, 8 000, then every 10 000 at most
    ({"first_recluster": 400, "window": 1500}, 800),
    ({"recluster_every": 3000, "window": 6000}, 2000),
    ({"first_recluster": 3000, "recluster_every": 4000}, 3000),  # no doubling at all
])
def test_the_last_doubling_job(cfg, end):
    assert doubling_end(LearnerConfig(**cfg)) == end


def _jobs(world: WorldConfig, n: int, seed: int):
    """(detected changes' transitions, each job's (trigger, recent), contexts in effect)."""
    c = WallWorld(world, seed=seed).step(n)
    lr = Learner()
    changes, jobs, last = [], [], None
    for i in range(0, n, 100):
        lr.learn_many(c.motor[i:i + 100], c.sensor[i:i + 100])
        changes += [e["transition"] for e in lr.pop_events() if e["kind"] == "change_detected"]
        if lr.pending and lr.pending["trigger"] != last:
            last = lr.pending["trigger"]
            jobs.append((last, lr.pending["recent"]))
    return changes, jobs, lr.partition.models.n_contexts


def test_an_early_false_alarm_is_reported_but_its_job_is_a_plain_search():
    # translate-rotate-3x2 does not change; seed 0 raises alarms at samples 1 600 and
    # 3 900 (transitions 1 506 and 3 712): both are reported, neither job looks for fresh
    # contexts, and the six configurations are found by the 2 000 job (with the looks:
    # eight, then six at 4 000)
    changes, jobs, k = _jobs(preset("translate-rotate-3x2"), 9000, 0)
    assert len(changes) == 2 and all(t < 8000 for t in changes)
    assert [r for t, r in jobs] == [None] * len(jobs) and k == 6


def test_a_change_after_the_doubling_jobs_keeps_its_look():
    world = WorldConfig(phases=parse_phases("12000:1,3;12000:0-4"))
    changes, jobs, _ = _jobs(world, 24000, 0)
    after = [t for t in changes if t > 8000]
    assert after, changes
    looks = [(t, r) for t, r in jobs if r is not None]
    assert looks, (jobs, after)
    t, r = looks[0]  # the first look is that change's job, after the doubling ones
    assert t >= 8000 and t - r == after[0], (jobs, after)


def test_resume_with_an_early_change_waiting_for_its_job():
    c = WallWorld(preset("translate-rotate-3x2"), seed=0).step(6000)
    again = assert_resume_exact(c, LearnerConfig(), lambda lr: lr.change_at >= 0,
                                "early change pending")
    assert again.n_transitions < doubling_end(again.config)
