"""Command mode: contexts as laws of how the sensors answer a command.

The planted world: a robot on a ring of positions, commands +1 / -1. In context A a
command moves it forward, in B the controls are reversed. Both contexts visit every
position equally and issue the same commands: only P(next position | position, command)
tells them apart, the case the position mode cannot model (its state is where the
motor is, and it predicts the next command as much as the next reading)."""

import numpy as np
import pytest

from hsmc import LearnerConfig
from hsmc.core.contexts import _pooled, estimate_models, neighbour_matrix
from hsmc.core.discretizer import row_neighbours
from hsmc.core.learner import Learner
from hsmc.core.state_check import validate_state
from hsmc.evaluation.metrics import adjusted_rand


def reversed_ring(n, seed=0, n_pos=24, dwell=800, noise=0.05):
    rng = np.random.default_rng(seed)
    flips = rng.random(n) < 1.0 / dwell
    lab = np.cumsum(flips) % 2
    u = rng.choice([-1, 1], size=n)
    step = np.where(lab == 0, u, -u)
    pos = np.r_[0, np.cumsum(step)[:-1]] % n_pos
    ang = 2 * np.pi * pos / n_pos
    sensor = np.column_stack([np.cos(ang), np.sin(ang)]) + rng.normal(0, noise, (n, 2))
    motor = u[:, None] + rng.normal(0, noise, (n, 1))
    return motor, sensor, lab


RING = dict(n_prototypes=24, n_commands=2)


def run(cfg, motor, sensor, batch=100):
    lr = Learner(cfg)
    ests = [lr.learn_many(motor[i:i + batch], sensor[i:i + batch])
            for i in range(0, len(motor), batch)]
    return lr, ests


@pytest.fixture(scope="module")
def ring():
    return reversed_ring(16000, seed=1)


def test_reversed_controls_are_found_only_by_the_command_mode(ring):
    motor, sensor, lab = ring
    h = len(lab) // 2
    scores = {}
    for mode in ("command", "position"):
        lr, ests = run(LearnerConfig(**RING, motor=mode), motor, sensor)
        top = np.vstack([e.contexts for e in ests])[h:, -1]
        scores[mode] = adjusted_rand(lab[h:], top)
        if mode == "command":
            assert [len(lv["contexts"]) for lv in lr.summary()["levels"]] == [2, 2]
            bits = np.mean(np.concatenate([e.surprise for e in ests])[h:])
    assert scores["command"] >= 0.9, scores  # measured 0.97
    assert scores["command"] - scores["position"] >= 0.3, scores  # position mode: 0.01, one context
    assert bits < 1.8  # knows the law: measured 1.06 (position mode 2.8)


def test_command_rows_predict_sensor_states():
    """Rows are (state, command) pairs, columns sensor states; rows sum to one and the
    factors of a transition are read at the sensor state it lands in."""
    n, u = 5, 3
    rng = np.random.default_rng(0)
    seq = rng.integers(0, n * u, 400)
    seq = seq[np.r_[True, seq[1:] != seq[:-1]]]
    prev, cur = seq[:-1], seq[1:]
    resp = np.ones((len(cur), 1))
    nb = np.array([[(i + 1) % n, (i + 2) % n] for i in range(n)])
    m = estimate_models(prev, cur, resp, resp, n, switch=0.1, weights=np.ones(1),
                        trans_prior=2.0, entry_prior=1.0, neighbours=nb, commands=u)
    assert m.trans.shape == (n * u, n, 1)
    np.testing.assert_allclose(m.trans.sum(1), 1.0)
    stay, _ = m.factors(prev, cur)
    np.testing.assert_allclose(stay[:, 0], 0.9 * m.trans[prev, cur // u, 0])


def test_row_neighbours_cover_nearby_states_under_every_command_but_not_the_row():
    nbrs = np.array([[1, 2], [0, 2], [1, 0]])
    out = row_neighbours(nbrs, 4)
    assert out.shape == (12, 11)
    for row in range(12):
        s, c = divmod(row, 4)
        want = {t * 4 + v for t in (s, *nbrs[s]) for v in range(4)} - {row}
        assert set(out[row].tolist()) == want


def test_resume_and_snapshot_check_in_command_mode(ring):
    motor, sensor, _ = ring
    cfg = LearnerConfig(**RING, motor="command", first_recluster=1500, apply_delay=600)
    n, cut = 9000, 4300
    _, ref = run(cfg, motor[:n], sensor[:n])
    lr, first = run(cfg, motor[:cut], sensor[:cut], batch=37)
    state = lr.state_dict()
    validate_state(state, cfg)
    again = Learner.from_snapshot(lr.snapshot())
    rest = [again.learn_many(motor[i:i + 100], sensor[i:i + 100]) for i in range(cut, n, 100)]
    got = np.vstack([e.contexts for e in first + rest])
    np.testing.assert_array_equal(got, np.vstack([e.contexts for e in ref]))
    bad = dict(state)
    bad["protos.cmd.centers"] = state["protos.cmd.centers"][:1]
    with pytest.raises(ValueError, match="protos.cmd.centers"):
        validate_state(bad, cfg)


def test_pooling_per_state_is_the_pooling_over_the_expanded_rows():
    """The fast pooling (sum per sensor state, one (P, P) product) is exactly the sum over
    the rows :func:`row_neighbours` names."""
    n, u, k = 7, 3, 2
    rng = np.random.default_rng(1)
    counts = rng.poisson(1.0, (n * u, n, k)).astype(float)
    nbrs = np.array([rng.choice(np.delete(np.arange(n), i), 3, replace=False)
                     for i in range(n)])
    fast = _pooled(counts, neighbour_matrix(nbrs, n), u)
    rows = neighbour_matrix(row_neighbours(nbrs, u), n * u)
    slow = np.asarray(rows @ counts.reshape(n * u, -1)).reshape(counts.shape)
    np.testing.assert_allclose(fast, slow)


@pytest.mark.parametrize("world, seed, steps, margin", [
    ("rooms", 0, 16000, 0.9),  # measured 1.00 (3 contexts); position mode finds one context
    ("arm", 2, 24000, 0.6),  # measured 0.84 (seeds 0-2: 0.74 0.58 0.84); position mode 0.00
    # the pendulum (gymnasium): tests/core/test_change_channels.py
])
def test_command_worlds_short_run(world, seed, steps, margin):
    from hsmc.sim import make_world

    c = make_world(world, seed=seed).step(steps)
    _, ests = run(LearnerConfig(motor="command"), c.motor, c.sensor)
    top = np.vstack([e.contexts for e in ests])[steps // 2:, -1]
    assert adjusted_rand(c.config[steps // 2:], top) >= margin
