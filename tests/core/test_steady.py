"""Steady re-fits: while the world is unchanged a re-clustering only re-fits the contexts
in effect; a change, a partition that moved, or a growing window bring the full search
back. Deterministic and snapshot-exact like every job."""

import numpy as np

from hsmc import Learner, LearnerConfig
from hsmc.core import learner as learner_mod
from hsmc.evaluation.metrics import adjusted_rand
from hsmc.sim.wall import WallWorld, WorldConfig, parse_phases, preset

from .resume import assert_resume_exact

SMALL = dict(window=6000, recluster_every=3000, first_recluster=1000)


def jobs(monkeypatch, cfg, chunk, level=-1):
    """Run the stream; return each job's steady flag and the estimates."""
    seen = []
    real = learner_mod.recluster

    def spy(*args, **kw):
        part = real(*args, **kw)
        seen.append(bool(part.info.get("steady")))
        return part

    monkeypatch.setattr(learner_mod, "recluster", spy)
    lr = Learner(cfg)
    ests = [lr.learn_many(chunk.motor[i:i + 100], chunk.sensor[i:i + 100])
            for i in range(0, len(chunk), 100)]
    return seen, np.vstack([e.contexts for e in ests])[:, level]


def test_a_stationary_world_gets_steady_jobs_and_keeps_its_accuracy(monkeypatch):
    # the first version's vocabulary: with moved prototypes at the median usage this
    # seed's 26 novelty moves (tail samples, in a world that does not change) each keep a
    # prototype, and the top level of this short-window run falls to 0.963 with steady
    # re-fits or without (1.000 with the first version's rule; README, "What still fails")
    c = WallWorld(preset("translate5"), seed=1).step(30000)
    seen, lab = jobs(monkeypatch, LearnerConfig(**SMALL, moved_usage="one"), c)
    assert not seen[0] and seen.count(True) >= 2, seen  # the early ones search
    _, full = jobs(monkeypatch, LearnerConfig(**SMALL, moved_usage="one", steady_refit=False), c)
    h = len(lab) // 2
    a, b = adjusted_rand(c.config[h:], lab[h:]), adjusted_rand(c.config[h:], full[h:])
    assert a >= 0.98 and a >= b - 0.01, (a, b)


def test_a_change_brings_the_full_search_back(monkeypatch):
    w = WorldConfig(phases=parse_phases("16000:0,1;14000:2,3,4"))
    c = WallWorld(w, seed=0).step(30000)
    seen, lab = jobs(monkeypatch, LearnerConfig(**SMALL), c, level=0)
    i = seen.index(True)  # steady while walls 0, 1 are all there is
    assert not all(seen[i:]), seen  # the new walls: a full search again
    _, full = jobs(monkeypatch, LearnerConfig(**SMALL, steady_refit=False), c, level=0)
    tail = slice(26000, 30000)
    a, b = adjusted_rand(c.config[tail], lab[tail]), adjusted_rand(c.config[tail], full[tail])
    print(seen, a, b)
    assert a >= b - 0.02, (a, b)


def test_resume_with_a_pending_steady_job():
    c = WallWorld(preset("translate5"), seed=2).step(24000)
    assert_resume_exact(c, LearnerConfig(**SMALL),
                        lambda lr: bool(lr.pending and lr.pending["steady"]), "steady job pending")


def _jobs_and_changes(cfg: LearnerConfig, chunk):
    """Each job's (trigger transition, steady flag), and the detected changes' transitions."""
    lr = Learner(cfg)
    jobs_, changes, last = [], [], None
    for i in range(0, len(chunk), 100):
        lr.learn_many(chunk.motor[i:i + 100], chunk.sensor[i:i + 100])
        changes += [e["transition"] for e in lr.pop_events() if e["kind"] == "change_detected"]
        if lr.pending and lr.pending["trigger"] != last:
            last = lr.pending["trigger"]
            jobs_.append((last, lr.pending["steady"]))
    return jobs_, changes


def test_no_steady_re_fit_while_the_window_holds_data_from_before_a_change():
    """A k chosen soon after a change is searched around again until the window is all
    after it: new walls among known ones kept three contexts for five when the steady
    re-fits took over (README, "What still fails")."""
    # a window longer than the doubled interval, so that a held partition's next job
    # would have been a steady re-fit 10 500 transitions after the change (seed 0)
    window = 12000
    c = WallWorld(WorldConfig(phases=parse_phases("12000:1,3;36000:0-4")), seed=0).step(48000)
    cfg = LearnerConfig(window=window, recluster_every=3000, first_recluster=1000)
    jobs_, changes = _jobs_and_changes(cfg, c)
    assert changes, "no change detected"
    for trigger, steady in jobs_:
        before = [t for t in changes if t <= trigger]
        if steady and before:
            assert trigger - before[-1] >= window, (trigger, before[-1], jobs_, changes)
    assert any(s and t > changes[-1] for t, s in jobs_), (jobs_, changes)  # and then again


def test_resume_keeps_the_last_change():
    w = WorldConfig(phases=parse_phases("12000:1,3;24000:0-4"))
    c = WallWorld(w, seed=0).step(20000)
    again = assert_resume_exact(c, LearnerConfig(**SMALL), lambda lr: lr.last_change >= 0
                                and lr.change_at < 0, "change kept after its job")
    assert again.last_change >= 12000
