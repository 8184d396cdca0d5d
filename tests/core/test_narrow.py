"""Narrow searches: while the window still grows but the last partition held and no change
was detected since, a re-clustering tries only the previous k and its neighbours (and
climbs on from the best), not the coarse look lower that escapes early over-splits.
A change brings the whole search back. Deterministic and snapshot-exact like every job."""

import numpy as np

from hsmc import Learner, LearnerConfig
from hsmc.core import learner as learner_mod
from hsmc.evaluation.metrics import adjusted_rand
from hsmc.sim.wall import WallWorld, WorldConfig, parse_phases, preset

from .resume import assert_resume_exact


def tried(monkeypatch, cfg, chunk):
    """Run the stream; return, per full job, (k_hint, the k it scored, narrow asked),
    and the top-level estimates."""
    seen = []
    real = learner_mod.recluster

    def spy(*args, **kw):
        part = real(*args, **kw)
        if "heldout" in part.info:
            seen.append((args[3], sorted(int(k) for k in part.info["heldout"]),
                         bool(kw.get("narrow"))))
        return part

    monkeypatch.setattr(learner_mod, "recluster", spy)
    lr = Learner(cfg)
    ests = [lr.learn_many(chunk.motor[i:i + 100], chunk.sensor[i:i + 100])
            for i in range(0, len(chunk), 100)]
    return seen, np.vstack([e.contexts for e in ests])[:, -1]


def test_a_partition_that_held_is_searched_around_its_k(monkeypatch):
    c = WallWorld(preset("translate5"), seed=0).step(30000)
    seen, lab = tried(monkeypatch, LearnerConfig(), c)
    narrow = [(hint, ks) for hint, ks, n in seen if n]
    assert narrow, seen  # the window (30 000) grows through this whole run
    for hint, ks in narrow:  # measured: k_hint 5, k 4-6 (the coarse look tried 1, 2, 4)
        assert min(ks) >= hint - 1 and 1 not in ks, seen
    wide, full = tried(monkeypatch, LearnerConfig(narrow_search=False), c)
    assert all(1 in ks for hint, ks, _ in wide if hint), wide  # the coarse look
    h = len(lab) // 2
    a, b = adjusted_rand(c.config[h:], lab[h:]), adjusted_rand(c.config[h:], full[h:])
    assert a >= 0.98 and a >= b - 0.01, (a, b)


def test_a_change_brings_the_whole_search_back(monkeypatch):
    w = WorldConfig(phases=parse_phases("16000:0,1;14000:0-4"))  # walls 2-4 appear
    c = WallWorld(w, seed=0).step(30000)
    seen, _ = tried(monkeypatch, LearnerConfig(), c)
    i = [n for _, _, n in seen].index(True)  # narrow while walls 0, 1 are all there is
    assert any(1 in ks and not n for _, ks, n in seen[i:]), seen  # the change: all of it


def test_resume_with_a_pending_narrow_job():
    c = WallWorld(preset("translate5"), seed=2).step(24000)
    assert_resume_exact(c, LearnerConfig(), lambda lr: bool(lr.pending and lr.pending["narrow"]),
                        "narrow job pending")
