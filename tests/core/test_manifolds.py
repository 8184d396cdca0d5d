"""Disjoint manifolds (hsmc/core/manifolds.py): with the jumps left out, the window's
states fall apart into one component per manifold that shares no states with another;
with the states' motor coordinates, nearly disjoint manifolds (joined by a few local
moves, at the same motor positions) are cut apart too."""

import numpy as np
import pytest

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


def _positions(n_per: int, n_lines: int) -> np.ndarray:
    """The motor coordinate of each line prototype: its position along the line."""
    return np.tile(np.arange(n_per, dtype=float), n_lines)[:, None]


def test_one_line_or_lines_joined_by_local_moves_are_no_candidate():
    rng = np.random.default_rng(1)
    one, _ = _walk(rng, 40, 1, 4000, switch=0.0)
    assert manifold_labels(one, _line_neighbours(40, 1), 40) is None
    # a slow walk's cheapest cut is across the line's length: it separates motor
    # positions, so it is no manifold boundary however few moves cross it
    assert manifold_labels(one, _line_neighbours(40, 1), 40, motor=_positions(40, 1)) is None
    seq, _ = _walk(rng, 40, 2, 4000, switch=0.08)
    nb = _line_neighbours(40, 2)
    nb[0, 0] = 40  # one local move between the lines: connected, one component
    assert manifold_labels(seq, nb, 80) is None
    # lines that are one band: every switch is a local move (to the same position)
    band = np.hstack([_line_neighbours(40, 2), (np.arange(80) + 40)[:, None] % 80])
    seq, _ = _walk(rng, 40, 2, 4000, switch=0.2)
    assert manifold_labels(seq, band, 80, motor=_positions(40, 2)) is None


def test_lines_joined_by_a_few_local_moves_are_nearly_disjoint_manifolds():
    """Where two walls' curves pass near each other a few switches are local moves and
    the lines are one component; at the same motor positions, cut by almost no local
    move, they are still two manifolds (three lines: the cut recurses)."""
    rng = np.random.default_rng(3)
    for n_lines in (2, 3):
        seq, truth = _walk(rng, 40, n_lines, 6000, switch=0.08)
        nb = _line_neighbours(40, n_lines)
        for line in range(1, n_lines):  # local moves at positions 0, 1 to the line before
            nb[line * 40 + np.arange(2), 0] = (line - 1) * 40 + np.arange(2)
        if n_lines == 2:
            assert manifold_labels(seq, nb, 80) is None  # one component
        lab = manifold_labels(seq, nb, 40 * n_lines, motor=_positions(40, n_lines))
        assert lab is not None and lab.max() == n_lines - 1
        # measured 0.867 and 0.973: the linked ends' few states go to either side
        assert adjusted_rand(truth, lab) >= 0.8


def test_two_walls_with_a_slow_motor_walk_are_two_contexts():
    """translate2 at sigma_m 0.25: the heading walk is slower than the walls' switches,
    so the spectral step cut the heading range in two and held-out scoring kept one
    context (ari 0.000 on seeds 0 and 2 over the second half of 20 000 steps) until the
    nearly disjoint manifolds (measured 0.994 and 0.994)."""
    for seed in (0, 2):
        c = WallWorld(WorldConfig(distances=(1.0, 1.5), sigma_m=0.25), seed=seed).step(20000)
        assert adjusted_rand(c.config[10000:], _contexts(Learner(), c, 0, 20000)[10000:, 0]) >= 0.97
    # near_cut=0: only disjoint components, the previous candidate (measured 0.000)
    off = _contexts(Learner(near_cut=0.0), c, 0, 20000)
    assert adjusted_rand(c.config[10000:], off[10000:, 0]) <= 0.2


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


def _contexts(lr: Learner, c, start: int, stop: int, batch: int = 100) -> np.ndarray:
    return np.vstack([lr.learn_many(c.motor[i : i + batch], c.sensor[i : i + batch]).contexts
                      for i in range(start, stop, batch)])


def test_resume_with_a_pending_job_keeps_its_motor_coordinates():
    """The job's motor coordinates are part of its inputs: a snapshot with a job pending
    resumes to the same bits, and a damaged ``pending.motor`` is refused by name."""
    c = WallWorld(WorldConfig(distances=(1.0, 1.5), sigma_m=0.25), seed=0).step(12000)
    ref = _contexts(Learner(), c, 0, 12000)
    lr, i = Learner(), 0
    first = []
    while i < 12000:  # until the first job is waiting: the one the cut decides (a job
        first.append(lr.learn_many(c.motor[i : i + 100], c.sensor[i : i + 100]).contexts)
        i += 100  # resumed without the coordinates gives other contexts, measured)
        if lr.pending is not None:
            break
    assert lr.pending["motor"].shape == (lr.config.n_prototypes, 1)
    bad = lr.state_dict()
    bad["pending.motor"] = bad["pending.motor"][:-1]
    with pytest.raises(ValueError, match="pending.motor"):
        Learner.from_state(bad)
    again = Learner.from_snapshot(lr.snapshot())
    rest = _contexts(again, c, i, 12000)
    np.testing.assert_array_equal(np.vstack(first + [rest]), ref)
