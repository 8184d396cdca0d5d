"""A job embeds the window's graph with the eigenvectors its k search needs, at most
twice: the first step's largest k plus two more, then, if the climb goes past them, all
k_max + 1. Growing one vector per climb step (a first version) embedded three times in a
translate5 job at 2 000 transitions and made it slower than the full embedding."""

from unittest.mock import patch

import numpy as np
import pytest

from hsmc import Learner, LearnerConfig
from hsmc.core import learner as learner_mod
from hsmc.core import recluster as rc
from hsmc.sim.wall import WallWorld, preset


def test_the_first_step_gets_two_more_and_a_climb_past_them_all():
    assert rc._vectors_for([1, 2, 3, 4, 6, 8, 12, 16], 0, 16) == 17  # a cold search
    assert rc._vectors_for([1, 2, 4, 5, 6], 0, 16) == 9  # around k = 5
    assert rc._vectors_for([7], 9, 16) == 0  # the look further is covered
    assert rc._vectors_for([9], 9, 16) == 17  # past them: all of them, once
    assert rc._vectors_for([16], 17, 16) == 0


@pytest.fixture(scope="module")
def early_job():
    """The job of translate5 seed 0 at 2 000 transitions (k = 5 in effect)."""
    jobs = []
    real = rc.recluster

    def spy(*a, **kw):
        jobs.append((a, kw))
        return real(*a, **kw)

    chunk = WallWorld(preset("translate5"), seed=0).step(3000)
    lr = Learner(LearnerConfig())
    with patch.object(learner_mod, "recluster", spy):
        for i in range(0, 3000, 100):
            lr.learn_many(chunk.motor[i:i + 100], chunk.sensor[i:i + 100])
    return next(j for j in jobs if len(j[0][0]) > 1500)


def test_a_job_near_the_contexts_in_effect_embeds_once_and_small(early_job, monkeypatch):
    asked = []
    real = rc.embed

    def counted(graph, n_vectors, **kw):
        asked.append(n_vectors)
        return real(graph, n_vectors, **kw)

    monkeypatch.setattr(rc, "embed", counted)
    (states, n, cfg, k_hint, *rest), kw = early_job
    part = rc.recluster(states, n, cfg, k_hint, *rest, **kw)
    assert k_hint == 5 and part.models.n_contexts == 5
    assert asked == [9]  # measured: grid 1, 2, 4, 5, 6 and the look further to 7
    assert np.isfinite(part.info["eigenvalues"]).all() and len(part.info["eigenvalues"]) == 9
