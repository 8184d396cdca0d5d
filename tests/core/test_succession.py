"""The succession matrix of the switching model (``LearnerConfig.follow_mix``): where a
jump out of each context lands, from the contexts in play together. In a world whose
contexts come in phases (two walls alternate, then two others) a switch pays only for
the contexts of its phase; in a world without phases the matrix is the flat weights. It
rides along in snapshots like the rest of the models."""

import numpy as np
import pytest

from hsmc import Learner
from hsmc.sim.wall import WallWorld, WorldConfig, parse_phases

BLOCK, K = 12, 4


def phased(seed: int, seg: int = 120, reps: int = 25):
    """Four contexts on disjoint blocks of states (a cycle each, with skips): 0 and 1
    alternate for the first half, 2 and 3 for the second."""
    rng = np.random.default_rng(seed)
    states, labels = [0], []
    for c in [0, 1] * reps + [2, 3] * reps:
        for _ in range(seg + rng.integers(-40, 40)):
            cur = states[-1]
            if cur // BLOCK != c:
                nxt = c * BLOCK + rng.integers(BLOCK)
            else:
                nxt = c * BLOCK + (cur % BLOCK + 1 + (rng.random() < 0.2)) % BLOCK
            states.append(int(nxt))
            labels.append(c)
    return np.array(states), np.array(labels)


# each state's nearest prototypes: the rest of its block (a move between blocks is a jump)
NEAR = np.array([[b * BLOCK + (i + j) % BLOCK for j in range(1, BLOCK)]
                 for b in range(K) for i in range(BLOCK)])


def test_the_matrix_learns_which_contexts_are_in_play_together():
    """A jump out of 0 lands on 0 or 1 and out of 2 on 2 or 3 (the planted phases), each
    near a half, far above the flat weights' quarter; the fit recovers the contexts."""
    from hsmc.core.contexts import fit_models

    states, labels = phased(0)
    models, gamma, _ = fit_models(states[:-1], states[1:], labels, BLOCK * K, n_iter=6,
                                  neighbours=NEAR, follow_mix=0.1)
    f = models.follow
    for a in range(K):
        mates = [a, a ^ 1]  # 0 with 1, 2 with 3
        others = [c for c in range(K) if c not in mates]
        assert f[a, mates].min() > 0.4 and f[a, others].max() < 0.06
    assert (gamma.argmax(1) == labels).mean() > 0.99


def test_without_phases_the_matrix_is_the_flat_weights():
    """Four contexts all in play in every block (no phases): each row of the matrix is the
    flat weights within a few hundredths, so nothing is gained by cutting a context into
    pieces that are in play together."""
    from hsmc.core.contexts import fit_models

    rng = np.random.default_rng(3)
    states, labels = phased(3)
    order = rng.permutation(len(labels) // 200)  # 200-transition runs, phases shuffled
    runs = [np.arange(i * 200, (i + 1) * 200) for i in order]
    idx = np.concatenate(runs)
    lab = labels[idx]
    seq = np.concatenate([[states[idx[0]]], states[1:][idx]])
    models, _, _ = fit_models(seq[:-1], seq[1:], lab, BLOCK * K, n_iter=4,
                              neighbours=NEAR, follow_mix=0.1)
    np.testing.assert_allclose(models.follow, np.broadcast_to(models.weights, (K, K)),
                               atol=0.05)


RETURN = WorldConfig(distances=(1.0, 1.5, 2.0, 2.5),
                     phases=parse_phases("6000:0,1;6000:2,3;4000:0,1"))
SMALL = dict(window=6000, recluster_every=2000)


def _feed(lr, chunk, start=0, stop=None, batch=100):
    stop = len(chunk) if stop is None else stop
    return [lr.learn_many(chunk.motor[i : min(i + batch, stop)],
                          chunk.sensor[i : min(i + batch, stop)])
            for i in range(start, stop, batch)]


def test_resume_keeps_the_succession_matrix_and_refuses_a_damaged_one():
    world = WallWorld(RETURN, seed=0).step(16000)
    ref = np.vstack([e.contexts for e in _feed(Learner(**SMALL), world)])
    lr = Learner(**SMALL)
    first = _feed(lr, world, stop=9000)
    follow = lr.partition.models.follow
    assert follow is not None and follow.shape == (lr.partition.models.n_contexts,) * 2
    state = lr.state_dict()
    np.testing.assert_array_equal(state["part.follow"], follow)
    bad = dict(state)
    bad["part.follow"] = follow * 2.0  # rows no longer distributions
    with pytest.raises(ValueError, match="part.follow"):
        Learner.from_state(bad)
    bad = dict(state)
    bad["part.near"] = state["part.near"] + lr.config.n_prototypes  # no such states
    with pytest.raises(ValueError, match="part.near"):
        Learner.from_state(bad)
    bad = {k: v for k, v in state.items() if k != "part.near"}
    with pytest.raises(ValueError, match="part.near"):
        Learner.from_state(bad)
    again = Learner.from_snapshot(lr.snapshot())
    np.testing.assert_array_equal(again.partition.models.follow, follow)
    rest = _feed(again, world, start=9000)
    np.testing.assert_array_equal(np.vstack([e.contexts for e in first + rest]), ref)


def test_without_the_matrix_the_models_have_none():
    world = WallWorld(RETURN, seed=0).step(4000)
    lr = Learner(follow_mix=None, **SMALL)
    _feed(lr, world)
    assert lr.partition is not None and lr.partition.models.follow is None
    assert "part.follow" not in lr.state_dict()


def test_jump_routes_compiled_and_numpy_agree():
    from hsmc.core.succession import JUMP, jump_route

    rng = np.random.default_rng(2)
    near = rng.integers(0, 30, (30, 5))
    dest = rng.integers(0, 30, 4000)
    for commands in (1, 3):
        prev = rng.integers(0, 30 * commands, 4000)
        a = jump_route(prev, dest, near, commands)
        b = jump_route(prev, dest, near, commands, compiled=False)
        np.testing.assert_array_equal(a, b)
        assert 0.5 < (a == JUMP).mean() < 1.0


def test_a_matrix_without_neighbours_is_refused():
    from hsmc.core.contexts import estimate_models

    states, labels = phased(0)
    resp = np.eye(K)[labels]
    with pytest.raises(ValueError, match="needs neighbours"):
        estimate_models(states[:-1], states[1:], resp, resp, BLOCK * K, switch=0.01,
                        weights=np.ones(K), trans_prior=1.0, entry_prior=1.0,
                        follow=np.full((K, K), 1.0 / K))


@pytest.mark.parametrize("n", [0, 7, 2000, 4999])
@pytest.mark.parametrize("k", [1, 3, 9])
def test_compiled_co_occurrence_equals_numpy(n, k):
    """The blocks' masses summed in one compiled pass give numpy's bits (k = 1: numpy sums
    the contiguous block pairwise), whole blocks and a short last one alike."""
    from hsmc.core.succession import together

    resp = np.random.default_rng(n + k).dirichlet(np.ones(k), n).reshape(n, k)
    for block in (7, 2000):
        fast, slow = together(resp, block, compiled=True), together(resp, block, compiled=False)
        assert fast.tobytes() == slow.tobytes()
