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
