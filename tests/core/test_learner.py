"""The learner's API: estimate shapes, events, summary, snapshots without pickle, any
sample dimension, fixed k, the viewer's pictures, the state dict and the read-only view.
Determinism, batching, snapshot exactness and bad input: ``test_check_learner.py``."""

import numpy as np
import pytest

from hsmc import Learner, LearnerConfig
from hsmc.sim.wall import WallWorld, preset

SMALL = dict(n_prototypes=60, warmup=400, first_recluster=1000, recluster_every=1500,
             window=4000, apply_delay=50)


@pytest.fixture(scope="module")
def stream():
    return WallWorld(preset("translate5"), seed=7).step(6000)


def test_estimate_shapes_and_api(stream):
    lr = Learner(**SMALL)
    est = lr.learn_many(stream.motor, stream.sensor)
    n = len(stream)
    assert est.states.shape == (n,) and est.contexts.shape == (n, 2)
    assert est.posterior.shape == (n, len(est.context_ids))
    assert est.surprise.shape == (n,)
    warm = SMALL["warmup"]
    assert np.all(est.states[:warm] == -1) and np.all(np.isnan(est.surprise[:warm]))
    assert est.states[warm:].min() >= 0 and est.states.max() < SMALL["n_prototypes"]
    late = est.posterior[-1000:]
    np.testing.assert_allclose(late.sum(1), 1.0, atol=1e-9)
    # the MAP context is the column with the largest posterior
    np.testing.assert_array_equal(est.context_ids[late.argmax(1)], est.contexts[-1000:, 0])
    assert np.all(np.isfinite(est.surprise[warm:])) and est.surprise[warm:].min() >= 0
    kinds = {e["kind"] for e in lr.pop_events()}
    assert {"recluster", "new_context"} <= kinds
    assert lr.pop_events() == []
    s = lr.summary()
    assert s["n_samples"] == n and len(s["levels"]) == 2 and s["version"] >= 1


def test_snapshot_contains_no_pickle(stream, tmp_path):
    lr = Learner(**SMALL)
    lr.learn_many(stream.motor[:3000], stream.sensor[:3000])
    lr.save(tmp_path / "s.npz")
    with np.load(tmp_path / "s.npz", allow_pickle=False) as z:
        assert all(z[k].dtype != object for k in z.files)
    with pytest.raises(ValueError, match="snapshot"):
        (tmp_path / "bad.npz").write_bytes(b"not a snapshot")
        Learner.load(tmp_path / "bad.npz")


def test_any_dimension_and_fixed_k():
    rng = np.random.default_rng(0)
    lr = Learner(LearnerConfig(**SMALL, k=3))
    est = lr.learn_many(rng.normal(size=(5000, 3)), rng.normal(size=(5000, 4)))
    assert len(np.unique(est.contexts[-500:, 0])) <= 3
    assert lr.models.n_contexts == 3


def test_inspect_gives_the_viewer_its_pictures(stream):
    lr = Learner(**SMALL)
    assert lr.inspect()["embedding"].shape == (0, 3)
    lr.learn_many(stream.motor, stream.sensor)
    info = lr.inspect()
    p = SMALL["n_prototypes"]
    assert info["prototypes"].shape == (p, 2) and info["transition_matrix"].shape == (p, p)
    assert sorted(info["order"].tolist()) == list(range(p))
    ids = set(lr.level_ids[0].tolist())
    assert set(info["prototype_context"].tolist()) <= ids
    emb = info["embedding"]
    assert emb.shape[1] == 3 and len(emb) == len(info["embedding_context"]) > p
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1) <= 1 + 1e-9, True)
    # prototypes grouped by context: the permuted matrix is heavier on its block diagonal
    ctx = info["prototype_context"][info["order"]]
    tm = info["transition_matrix"][np.ix_(info["order"], info["order"])]
    same = ctx[:, None] == ctx[None, :]
    assert tm[same].sum() > 0.7 * tm.sum()


def test_state_dict_round_trip_and_load_into_a_used_learner(stream):
    lr = Learner(**SMALL)
    lr.learn_many(stream.motor[:2500], stream.sensor[:2500])
    state = lr.state_dict()
    assert all(isinstance(v, np.ndarray) for k, v in state.items() if k != "meta")
    used = Learner(**SMALL)
    used.learn_many(stream.motor[:4000], stream.sensor[:4000])  # a different state
    used.load_state(state)
    fresh = Learner.from_state(state)
    a = lr.learn_many(stream.motor[2500:], stream.sensor[2500:])
    for other in (used, fresh):
        b = other.learn_many(stream.motor[2500:], stream.sensor[2500:])
        for field in ("states", "surprise", "contexts", "posterior", "context_ids"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    with pytest.raises(ValueError, match="another config"):
        Learner().load_state(state)


def test_view_is_a_copy(stream):
    lr = Learner(**SMALL)
    lr.learn_many(stream.motor[:3000], stream.sensor[:3000])
    v = lr.view()
    assert v.version == lr.version >= 1 and v.partition is lr.view().partition
    before = lr.inspect()
    v.transition_counts[:] = -1
    v.prototypes[:] = 0
    after = lr.inspect()
    for key in ("prototypes", "transition_matrix", "order", "embedding"):
        np.testing.assert_array_equal(before[key], after[key])
