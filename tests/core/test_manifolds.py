"""Disjoint manifolds (hsmc/core/manifolds.py): with the jumps left out, the window's
states fall apart into one component per manifold that shares no states with another."""

import numpy as np

from hsmc import Learner
from hsmc.core.manifolds import manifold_labels, pooled
from hsmc.evaluation.metrics import adjusted_rand
from hsmc.sim import make_world
from hsmc.sim.wall import WallWorld, WorldConfig


def _line_neighbours(n_per: int, n_lines: int, m: int = 2) -> np.ndarray:
    """Prototypes on parallel lines; each one's m nearest are its neighbours on its line."""
    out = []
    for line in range(n_lines):
        base = line * n_per
        for i in range(n_per):
            near = sorted(range(n_per), key=lambda j: (abs(j - i), j))[1 : m + 1]
            out.append([base + j for j in near])
    return np.array(out, dtype=np.int64)


def _walk(rng, n_per: int, n_lines: int, steps: int, switch: float) -> tuple:
    pos, line, seq, truth = n_per // 2, 0, [], []
    for _ in range(steps):
        if rng.random() < switch:
            line = int(rng.integers(n_lines))  # a jump to another line, same position
        else:
            pos = int(np.clip(pos + rng.choice([-1, 1]), 0, n_per - 1))
        seq.append(line * n_per + pos)
        truth.append(line)
    return np.array(seq), np.array(truth[1:])


def test_two_lines_joined_only_by_jumps_are_two_manifolds():
    rng = np.random.default_rng(0)
    seq, truth = _walk(rng, 40, 2, 4000, switch=0.08)
    lab = manifold_labels(seq, _line_neighbours(40, 2), 80)
    assert lab is not None and lab.max() == 1
    assert adjusted_rand(truth, lab) == 1.0  # every transition by the line it lands on


def test_one_line_or_lines_joined_by_local_moves_are_no_candidate():
    rng = np.random.default_rng(1)
    one, _ = _walk(rng, 40, 1, 4000, switch=0.0)
    assert manifold_labels(one, _line_neighbours(40, 1), 40) is None
    seq, _ = _walk(rng, 40, 2, 4000, switch=0.08)
    nb = _line_neighbours(40, 2)
    nb[0, 0] = 40  # one local move between the lines: connected, one manifold
    assert manifold_labels(seq, nb, 80) is None


def test_a_tiny_component_is_unknown_not_a_manifold():
    rng = np.random.default_rng(2)
    seq, _ = _walk(rng, 40, 2, 4000, switch=0.08)
    seq = np.r_[seq, 200, 201, 200]  # a stray visit to an island of two states
    nb = np.vstack([_line_neighbours(40, 2), np.zeros((122, 2), np.int64)])
    nb[200], nb[201] = [201, 0], [200, 0]
    lab = manifold_labels(seq, nb, 202)
    assert lab.max() == 1 and (lab[-3:] == -1).all()


def test_two_far_walls_are_two_contexts_on_seeds_that_pooled_them():
    """translate2-far seeds 5 and 6 found one context for both walls (measured ari_top
    0.000 at 60 000 steps) until the manifold candidate."""
    for seed in (5, 6):
        c = make_world("translate2-far", seed).step(20000)
        lr = Learner()
        ctx = np.vstack([lr.learn_many(c.motor[i : i + 100], c.sensor[i : i + 100]).contexts
                         for i in range(0, 20000, 100)])
        assert adjusted_rand(c.config[10000:], ctx[10000:, -1]) >= 0.97  # measured 1.000


def test_pooled_counts_the_contexts_that_hold_two_manifolds():
    parts = np.repeat([0, 1, 2, -1], 100)
    apart = np.repeat([0, 1, 2, 2], 100)
    assert pooled(apart, parts) == 0
    two_in_one = np.repeat([0, 1, 1, 0], 100)  # context 1 holds manifolds 1 and 2
    assert pooled(two_in_one, parts) == 1
    stray = apart.copy()
    stray[:5] = 1  # 5 % of manifold 0 in context 1: under the 10 % a pooled one needs
    assert pooled(stray, parts) == 0


def test_contexts_that_pool_two_disjoint_walls_give_way_on_a_tie():
    """Walls 1.0, 1.5, 3.5: the contexts in effect were {1.0} and {1.5, 3.5}; the three
    walls apart predicted no better (a tie: -3.8874 against -3.8859 bits), so they stayed
    (ari 0.600 at 40 000 steps) until a tie went to the partition that keeps disjoint
    manifolds apart."""
    c = WallWorld(WorldConfig(distances=(1.0, 1.5, 3.5)), seed=2).step(12000)
    lr = Learner()
    ctx = np.vstack([lr.learn_many(c.motor[i : i + 100], c.sensor[i : i + 100]).contexts
                     for i in range(0, 12000, 100)])
    assert adjusted_rand(c.config[8000:], ctx[8000:, 0]) >= 0.97
