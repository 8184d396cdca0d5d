"""Where a switch lands (``LearnerConfig.switch_landing``): at a jump, a switch into a
context lands partly where one chain over all states goes from the state left, not only
by the new context's occupancy. Far walls walked slowly (translate2-far at sigma_m 0.25)
then keep their two contexts, which one context outscored on held-out data. A
distribution, deterministic and snapshot-exact like every model."""

import numpy as np
import pytest

from hsmc import Learner, LearnerConfig
from hsmc.core.landing import landing_factor
from hsmc.evaluation.metrics import adjusted_rand
from hsmc.sim import make_world

from .resume import assert_resume_exact

ON = LearnerConfig(switch_landing=0.25)


def test_a_landing_is_a_distribution_over_the_new_contexts_states():
    """For every state left and context, sum_j entry[j, c] * factor = 1: the landing
    reweights the occupancy by the chain's row, it does not add mass."""
    rng = np.random.default_rng(0)
    p, k = 12, 3
    row = rng.random((p, p))
    row /= row.sum(1, keepdims=True)
    entry = rng.random((p, k))
    entry /= entry.sum(0, keepdims=True)
    z = row @ entry
    prev = np.repeat(np.arange(p), p)
    dest = np.tile(np.arange(p), p)
    for mix in (0.25, 0.5, 1.0):
        g = landing_factor(row, z, prev, dest, mix)
        mass = (entry[dest] * g).reshape(p, p, k).sum(1)  # (state left, context)
        np.testing.assert_allclose(mass, 1.0, rtol=1e-12)
    local = np.zeros(len(prev), dtype=bool)  # no jump: the occupancy alone
    np.testing.assert_array_equal(landing_factor(row, z, prev, dest, 0.5, local), 1.0)


def _contexts(cfg: LearnerConfig, steps: int = 16000, seed: int = 0):
    chunk = make_world("translate2-far", seed, sigma_m=0.25).step(steps)
    lr = Learner(cfg)
    est = [lr.learn_many(chunk.motor[i:i + 100], chunk.sensor[i:i + 100])
           for i in range(0, steps, 100)]
    ari = adjusted_rand(chunk.config[-4000:], np.concatenate([e.contexts[:, 0]
                                                                for e in est])[-4000:])
    return lr, chunk, ari


def test_slowly_walked_far_walls_keep_two_contexts():
    """The job at sample 8 400 merged the walls into one context with the occupancy
    landing (measured: one context on seeds 0-4 from there); with the landing they stay
    two, and each wall is one of them."""
    off, chunk, ari_off = _contexts(LearnerConfig())
    on, _, ari_on = _contexts(ON)
    assert len(off.level_ids[0]) == 1  # the failure this fixes
    assert len(on.level_ids[0]) == 2
    assert ari_off < 0.1 and ari_on > 0.9  # measured 0.000 and 1.000 (last 4 000 samples)
    lab = on.learn_many(chunk.motor[:1], chunk.sensor[:1])  # a live estimate goes on
    assert lab.contexts.shape == (1, on.n_levels)


def test_resume_with_a_landing_model_in_effect_and_a_job_pending():
    chunk = make_world("translate2-far", 1, sigma_m=0.25).step(9000)
    again = assert_resume_exact(
        chunk, ON, lambda lr: lr.partition is not None and lr.pending is not None
        and lr.partition.models.landing is not None, "landing model with a pending job")
    assert again.partition.models.landing_mix == 0.25


def test_off_keeps_the_occupancy_landing():
    lr, _, _ = _contexts(LearnerConfig(switch_landing=0.0), steps=4000)
    assert lr.partition is not None and lr.partition.models.landing is None


def test_a_damaged_landing_in_a_snapshot_is_one_clear_error():
    lr, _, _ = _contexts(ON, steps=6000)
    state = lr.state_dict()
    assert "part.landing" in state
    bad = dict(state)
    bad["part.landing"] = state["part.landing"] * 2.0  # rows no longer distributions
    with pytest.raises(ValueError, match="part.landing"):
        Learner.from_state(bad)
    bad = {k: v for k, v in state.items() if k not in ("part.near", "part.follow")}
    with pytest.raises(ValueError, match="part.landing"):
        Learner.from_state(bad)
