"""The usual batch in one compiled pass (:mod:`hsmc.core.fast_block`) and the compiled
per-block pieces around it (feature scale, prototype rescale, nearest prototype, input
check) keep every bit: the same estimates and learner state as the general path, over
worlds and configs that take each branch; and the pass is what most batches take."""

import numpy as np
import pytest

from hsmc import Learner, LearnerConfig
from hsmc.core import fast_block, scaling
from hsmc.core.jit import COMPILED
from hsmc.core.prototypes import _argmin_after, _rescaled, _standardized
from hsmc.core.scaling import FeatureScale
from hsmc.core.validate import _all_finite
from hsmc.sim import make_world

pytestmark = pytest.mark.skipif(not COMPILED, reason="the compiled path needs numba")

MOST = 0.75  # share of the batches the pass takes, at least (measured 0.85-0.92 here)
FIELDS = ("states", "contexts", "posterior", "context_ids", "surprise", "version")


def _run(world, steps, batch, over, seed, fast, monkeypatch):
    w = make_world(world, seed=seed)
    chunk = w.step(steps)
    if w.motor_kind == "command":
        over = dict(over, motor="command", change_channels=w.change_channels)
    taken = [0, 0]  # batches the pass took, batches (blocks of a call) seen
    real = fast_block.FastBlock._fast_block

    def counted(self, x, states):
        out = real(self, x, states) if fast else None
        taken[0] += out is not None
        taken[1] += 1
        return out

    monkeypatch.setattr(Learner, "_fast_block", counted)
    lr = Learner(LearnerConfig(**over))
    ests = [lr.learn_many(chunk.motor[i:i + batch], chunk.sensor[i:i + batch])
            for i in range(0, steps, batch)]
    monkeypatch.undo()
    return lr, ests, taken


def _same_state(a, b):
    assert a.keys() == b.keys()
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape, k
            np.testing.assert_array_equal(x, y, err_msg=k)
        else:
            assert x == y, k


@pytest.mark.parametrize("world,steps,batch,over,seed", [
    ("translate5", 12000, 100, {}, 0),
    ("translate-rotate-3x2", 12000, 37, {}, 1),  # batches cut across blocks and jobs
    ("translate1", 4000, 1, {}, 2),  # one sample per call, as a fleet sends them
    ("translate5-return", 12000, 250, {"follow_mix": None}, 0),  # the flat model
    ("translate5", 9000, 100, {"n_levels": 1}, 3),
    ("translate5", 9000, 100, {"n_levels": 3}, 0),
    ("translate5", 9000, 100, {"reread_window": False, "robust_scale": True}, 4),
    ("arm", 12000, 100, {}, 0),  # commands: rows are (state, command) pairs
])
def test_fast_batch_is_the_general_batch(world, steps, batch, over, seed, monkeypatch):
    fast, ests_f, (taken, seen) = _run(world, steps, batch, over, seed, True, monkeypatch)
    slow, ests_s, (none, _) = _run(world, steps, batch, over, seed, False, monkeypatch)
    assert none == 0
    assert len(ests_f) == len(ests_s)
    for a, b in zip(ests_f, ests_s, strict=True):
        for f in FIELDS:
            x, y = getattr(a, f), getattr(b, f)
            assert x.dtype == y.dtype, f
            np.testing.assert_array_equal(x, y, err_msg=f)
    _same_state(fast.state_dict(), slow.state_dict())
    assert fast.pop_events() == slow.pop_events()
    # the pass is the usual one: most batches take it (all but those before the first
    # partition and those a job is due in, applied or a change detected)
    assert taken >= MOST * seen, (taken, seen)


def test_fast_batch_falls_back_when_a_job_is_due(monkeypatch):
    """A batch that reaches the next trigger is not the pass's: it leaves it to the
    general path without touching the learner."""
    lr = Learner(LearnerConfig())
    chunk = make_world("translate5", seed=0).step(3000)
    for i in range(0, 2000, 100):
        lr.learn_many(chunk.motor[i:i + 100], chunk.sensor[i:i + 100])
    assert lr.partition is not None
    x = np.hstack([chunk.motor[2000:2100], chunk.sensor[2000:2100]])
    states = lr.protos.classify(x)
    before = {k: np.array(v, copy=True) for k, v in lr.state_dict().items()
              if isinstance(v, np.ndarray)}
    lr.next_trigger = lr.n_transitions + 1  # a job due inside the batch
    assert lr._fast_block(x, states) is None
    after = lr.state_dict()
    for k, v in before.items():
        np.testing.assert_array_equal(v, after[k], err_msg=k)


@pytest.mark.parametrize("seed", range(4))
def test_feature_scale_compiled_is_numpy(seed, monkeypatch):
    rng = np.random.default_rng(seed)
    d = (1, 2, 3, 9)[seed]
    for clip in (0.0, 5.0):  # the plain moments and the robust scale's clean blocks
        warm = rng.standard_normal((400, d)) * rng.uniform(0.1, 10, d)
        a, b = FeatureScale(0.99, clip), FeatureScale(0.99, clip)
        a.fit(warm)
        b.fit(warm)
        for _ in range(20):
            x = rng.standard_normal((100, d)) * 0.5
            x[0] = -0.0  # signed zeros sum as numpy sums them
            a.update(x, a.winsorize(x))
            monkeypatch.setattr(scaling, "COMPILED", False)
            b.update(x, b.winsorize(x))
            monkeypatch.undo()
            for f in ("n", "mean", "scale", "lo", "hi"):
                np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
            for k, v in a.state().items():
                np.testing.assert_array_equal(v, b.state()[k], err_msg=k)


def test_winsorize_compiled_check_is_numpy():
    fs = FeatureScale(1.0, 5.0)
    fs.fit(np.random.default_rng(0).standard_normal((500, 2)))
    inside = np.zeros((10, 2))
    assert fs.winsorize(inside) is inside  # nothing outside: the array itself
    far = inside.copy()
    far[7, 1] = 1e6
    out = fs.winsorize(far)
    assert out is not far and out[7, 1] == fs.hi[1]


@pytest.mark.parametrize("seed", range(3))
def test_compiled_nearest_pieces_are_numpy(seed):
    rng = np.random.default_rng(seed)
    centers, x = rng.standard_normal((150, 3)), rng.standard_normal((100, 3))
    mean, scale = rng.standard_normal(3), rng.uniform(0.5, 2.0, 3)
    z, sq = _rescaled(centers, mean, scale)
    ref = (centers - mean) / scale
    np.testing.assert_array_equal(z, ref)
    np.testing.assert_array_equal(sq, (ref * ref).sum(1))
    np.testing.assert_array_equal(_standardized(x, mean, scale), (x - mean) / scale)
    d = x @ (z + z).T
    d[3, 5] = np.nan  # numpy's argmin takes the first NaN
    d[4, :2] = -np.inf  # and the first of tied smallest
    np.testing.assert_array_equal(_argmin_after(sq, d), np.argmin(sq - d, axis=1))


def test_all_finite_finds_every_kind_of_bad_value():
    m = np.zeros((4, 3))
    assert _all_finite(m)
    for bad in (np.nan, np.inf, -np.inf):
        m[2, 1] = bad
        assert not _all_finite(m)
