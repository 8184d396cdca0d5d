"""A job's candidates scored on threads (``Learner(job_map=pool.map)``, the service's
``--job-threads``) give the estimates of the same job in one thread, bit for bit; and the
scores that run beside the candidate k (the contexts in effect, fresh contexts since a
change) run with the lazy builtin ``map`` too."""

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from hsmc import Learner, LearnerConfig
from hsmc.core import learner as learner_mod
from hsmc.core.recluster import recluster
from hsmc.service.common import LearnerPool
from hsmc.sim.wall import WallWorld, WorldConfig, parse_phases

SMALL = dict(window=6000, recluster_every=3000, first_recluster=1000)
REAL = learner_mod.recluster


def _world():
    w = WorldConfig(phases=parse_phases("9000:0,1;9000:2,3,4"))
    return WallWorld(w, seed=0).step(18000)


def _run(cfg, chunk, monkeypatch, job_map=None):
    infos = []

    def spy(*args, **kw):
        part = REAL(*args, **kw)
        infos.append(part.info)
        return part

    monkeypatch.setattr(learner_mod, "recluster", spy)
    lr = Learner(cfg, job_map=job_map)
    ests = [lr.learn_many(chunk.motor[i:i + 100], chunk.sensor[i:i + 100])
            for i in range(0, len(chunk), 100)]
    return lr, ests, infos


def test_threaded_candidates_give_the_same_estimates(monkeypatch):
    c = _world()
    cfg = LearnerConfig(**SMALL)
    one, a, infos = _run(cfg, c, monkeypatch)
    calls = []
    with ThreadPoolExecutor(2) as pool:
        def pmap(fn, jobs):
            jobs = list(jobs)
            calls.append(len(jobs))
            return pool.map(fn, jobs)

        two, b, infos2 = _run(cfg, c, monkeypatch, job_map=pmap)
    assert max(calls) >= 5  # a grid of candidates (and side jobs) went to the pool
    assert any("recent" in i for i in infos), "no job with fresh contexts since a change"
    assert any("warm_start" in i for i in infos)
    assert infos == infos2
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x.contexts, y.contexts)
        assert np.array_equal(x.posterior, y.posterior)
    assert one.snapshot() == two.snapshot()


def test_the_side_scores_run_with_a_lazy_map():
    """builtins.map is lazy: the scores beside the candidate k (here the fresh contexts
    since a change) must still be computed and compared."""
    c = _world()
    cfg = LearnerConfig(**SMALL)
    lr = Learner(cfg)
    for i in range(0, 10500, 100):
        lr.learn_many(c.motor[i:i + 100], c.sensor[i:i + 100])
    states = lr.window.ordered()[0]
    nbrs = lr.protos.neighbours(cfg.neighbours)
    prev = lr.partition.models
    part = recluster(states, cfg.n_prototypes, cfg, prev.n_contexts, prev, nbrs, recent=1500)
    assert "recent" in part.info and "warm_start" in part.info
    with ThreadPoolExecutor(2) as pool:
        again = recluster(states, cfg.n_prototypes, cfg, prev.n_contexts, prev, nbrs,
                          recent=1500, pmap=pool.map)
    assert again.info == part.info
    assert np.array_equal(again.labels, part.labels)
    assert np.array_equal(again.models.trans, part.models.trans)


def test_the_pool_gives_its_learners_the_score_threads():
    pool = LearnerPool(None, recluster="inline", job_threads=2)
    try:
        assert pool.new().job_map is not None
    finally:
        pool.close()
    one = LearnerPool(None, recluster="inline", job_threads=1)
    assert one.new().job_map is None
    one.close()
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="--job-threads"):
            LearnerPool(None, recluster="inline", job_threads=bad)


@pytest.mark.skipif(not hasattr(os, "getpriority"), reason="per-thread nice values: Linux")
def test_score_threads_run_below_the_receive_path():
    """The score threads are niced (10); the job's own thread, its critical path, and the
    caller are not."""
    import threading

    def nice() -> int:
        return os.getpriority(os.PRIO_PROCESS, threading.get_native_id())

    mine = nice()
    pool = LearnerPool(None, recluster="thread", job_threads=2)
    try:
        job = pool.executor.submit(nice).result(timeout=30)
        score = pool.scorer.submit(nice).result(timeout=30)
    finally:
        pool.close()
    assert nice() == mine and job == mine
    assert score >= max(10, mine)
