import numpy as np
import pytest

from hsmc import Learner, LearnerConfig
from hsmc.sim.wall import WallWorld, preset

SMALL = dict(n_prototypes=60, warmup=400, first_recluster=1000, recluster_every=1500,
             window=4000, apply_delay=50)


@pytest.fixture(scope="module")
def stream():
    return WallWorld(preset("translate5"), seed=7).step(6000)


def run(learner, chunk, sizes):
    out, i = [], 0
    for n in sizes:
        if i >= len(chunk):
            break
        out.append(learner.learn_many(chunk.motor[i : i + n], chunk.sensor[i : i + n]))
        i += n
    return out


def cat(ests, field):
    return np.concatenate([getattr(e, field) for e in ests])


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


def test_estimates_do_not_depend_on_batching(stream):
    a = run(Learner(**SMALL), stream, [100] * 60)
    rng = np.random.default_rng(0)
    b = run(Learner(**SMALL), stream, rng.integers(1, 250, 200).tolist() + [6000])
    c = [Learner(**SMALL)]
    ones = [c[0].learn_one(stream.motor[i], stream.sensor[i]) for i in range(2500)]
    # discrete outputs are identical for any batching; floats agree to rounding
    # (byte-identical for the same batching, see the snapshot test)
    for field in ("states", "version"):
        np.testing.assert_array_equal(cat(a, field), cat(b, field))
        np.testing.assert_array_equal(cat(a, field)[:2500], cat(ones, field))
    np.testing.assert_allclose(cat(a, "surprise"), cat(b, "surprise"), rtol=1e-12)
    np.testing.assert_allclose(cat(a, "surprise")[:2500], cat(ones, "surprise"), rtol=1e-12)
    np.testing.assert_array_equal(np.vstack([e.contexts for e in a]),
                                  np.vstack([e.contexts for e in b]))


@pytest.mark.parametrize("cut", [300, 2222, 4100])
def test_snapshot_resume_is_exact(stream, cut, tmp_path):
    # cut=300: still warming up; 2222: a re-clustering is pending (delay 400); 4100: settled
    cfg = dict(SMALL, apply_delay=400)
    ref = Learner(**cfg)
    full = run(ref, stream, [cut, len(stream) - cut])
    lr = Learner(**cfg)
    run(lr, stream, [cut])
    path = tmp_path / "snap.npz"
    lr.save(path)
    back = Learner.load(path)
    rest = back.learn_many(stream.motor[cut:], stream.sensor[cut:])
    for field in ("states", "surprise", "version", "contexts", "posterior", "context_ids"):
        np.testing.assert_array_equal(getattr(full[1], field), getattr(rest, field))


def test_snapshot_contains_no_pickle(stream, tmp_path):
    lr = Learner(**SMALL)
    lr.learn_many(stream.motor[:3000], stream.sensor[:3000])
    lr.save(tmp_path / "s.npz")
    with np.load(tmp_path / "s.npz", allow_pickle=False) as z:
        assert all(z[k].dtype != object for k in z.files)
    with pytest.raises(ValueError, match="snapshot"):
        (tmp_path / "bad.npz").write_bytes(b"not a snapshot")
        Learner.load(tmp_path / "bad.npz")


@pytest.mark.parametrize("motor, sensor, field", [
    (np.zeros((3, 1)), np.zeros((4, 1)), "sensor"),
    (np.full((2, 1), np.nan), np.zeros((2, 1)), "motor"),
    (np.zeros((2, 1)), np.array([[1.0], [np.inf]]), "sensor"),
    (np.zeros((0, 1)), np.zeros((0, 1)), "empty"),
    (np.zeros(3), np.zeros(3), "motor"),
    ([["a"]], [[1.0]], "motor"),
])
def test_bad_input_raises_and_leaves_learner_unchanged(stream, motor, sensor, field):
    lr = Learner(**SMALL)
    lr.learn_many(stream.motor[:500], stream.sensor[:500])
    before = lr.snapshot()
    with pytest.raises(ValueError, match=field):
        lr.learn_many(motor, sensor)
    assert lr.snapshot() == before


def test_dimension_change_mid_stream_is_rejected(stream):
    lr = Learner(**SMALL)
    lr.learn_many(stream.motor[:10], stream.sensor[:10])
    with pytest.raises(ValueError, match="sensor: dimension changed"):
        lr.learn_many(np.zeros((2, 1)), np.zeros((2, 2)))


def test_any_dimension_and_fixed_k():
    rng = np.random.default_rng(0)
    lr = Learner(LearnerConfig(**SMALL, k=3))
    est = lr.learn_many(rng.normal(size=(5000, 3)), rng.normal(size=(5000, 4)))
    assert len(np.unique(est.contexts[-500:, 0])) <= 3
    assert lr.models.n_contexts == 3


def test_config_is_validated():
    with pytest.raises(ValueError):
        LearnerConfig(k=0)
    with pytest.raises(ValueError):
        LearnerConfig(n_prototypes=500, warmup=100)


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
