"""The vocabulary follows the world: a prototype moved to a new region stays there, and
with ``reread_window`` the window is re-read when prototypes move, so what was seen before
a region had states of its own is described in the states it has now. Each keeps the
learner deterministic and snapshot-exact."""

import numpy as np
import pytest

from hsmc.core.window import TransitionWindow


def test_window_reclassify_rereads_the_samples_and_collapses_runs():
    w = TransitionWindow(5)
    pts = np.arange(7.0)[:, None] * [1.0, 0.0]
    w.extend(np.array([1, 2, 3, 2, 1, 4, 3]), np.arange(7), pts)  # holds samples 2..6
    w.reclassify(lambda p: (p[:, 0] >= 4).astype(int))  # 0 0 1 1 1 -> 0 1
    s, lab = w.ordered()
    np.testing.assert_array_equal(s, [0, 1])
    np.testing.assert_array_equal(lab, [2, 4])  # a run keeps its first label
    np.testing.assert_array_equal(w.ordered_points()[:, 0], [2.0, 4.0])
    again = TransitionWindow(5)
    again.load_state(w.state_dict())
    np.testing.assert_array_equal(again.ordered_points(), w.ordered_points())
    with pytest.raises(ValueError, match="samples"):
        w.extend(np.array([3]), np.array([9]))  # a window keeps all samples or none


def moves_of(lr, chunk) -> tuple[dict[int, int], dict[int, list[int]]]:
    """Feed ``chunk``; returns the moves so far every 100 samples, and each state's move
    samples (from the ``new_states`` events)."""
    so_far, when = {}, {}
    for i in range(0, len(chunk.motor), 100):
        lr.learn_many(chunk.motor[i : i + 100], chunk.sensor[i : i + 100])
        so_far[i + 100] = lr.protos.moved
        for e in lr.pop_events():
            if e["kind"] == "new_states":
                for s in e["states"]:
                    when.setdefault(s, []).append(e["sample"])
    return so_far, when


def shortest_stay(when: dict[int, list[int]]) -> int:
    gaps = [b - a for t in when.values() for a, b in zip(t[:-1], t[1:], strict=True)]
    return min(gaps, default=10**9)


def test_a_prototype_moved_to_a_new_region_stays_there():
    from hsmc import Learner
    from hsmc.sim.wall import WallWorld, WorldConfig, parse_phases

    # five walls need more prototypes at the novelty spacing than there are (measured:
    # about 170 of 150), so prototypes keep moving; the question is whether they stay
    cfg = WorldConfig(phases=parse_phases("6000:0,1,2;14000:0-4"))
    c = WallWorld(cfg, seed=0).step(20000)
    settled, when = moves_of(Learner(settle=30, moved_usage="one"), c)
    first, w0 = moves_of(Learner(moved_usage="one"), c)  # the first version's rule
    assert settled[12000] - settled[6000] >= 20  # the new walls got states (measured 175)
    assert shortest_stay(when) >= 30 * 100  # each stays >= settle blocks
    # without settling a prototype just moved, least used of all, moved again as soon as
    # its wall went unvisited for a block, and walls traded prototypes: 287 moves in the
    # last 8 000 samples against 110
    assert shortest_stay(w0) <= 1000
    assert settled[20000] - settled[12000] <= 0.6 * (first[20000] - first[12000])


@pytest.fixture(scope="module")
def appearing():
    from hsmc.sim.wall import WallWorld, WorldConfig, parse_phases

    cfg = WorldConfig(phases=parse_phases("8000:0,1;12000:2,3,4"))
    return WallWorld(cfg, seed=0).step(20000)


def run(chunk, lr=None):
    from hsmc import Learner

    lr = lr or Learner(reread_window=True)
    for i in range(0, len(chunk), 100):
        lr.learn_many(chunk.motor[i : i + 100], chunk.sensor[i : i + 100])
    return lr


def agreement(lr) -> float:
    """Share of the window's states that are what the prototypes now call its samples."""
    states, points = lr.window.ordered()[0], lr.window.ordered_points()
    return float((lr.protos.classify(points) == states).mean())


def test_the_window_is_reread_when_prototypes_move(appearing, monkeypatch):
    lr = run(appearing)
    assert lr.protos.moved >= 20  # three walls appeared and got prototypes
    assert agreement(lr) >= 0.97  # measured 0.990 (the rest: drift since the last move)

    def hand_over_only(self, moved, last_x):  # the older rule: a moved state's past goes
        self.window.remap(moved)  # to the prototype now covering its old place
        self.counts = self._window_counts()

    from hsmc.core.learner import Learner

    monkeypatch.setattr(Learner, "_relocate", hand_over_only)
    assert agreement(run(appearing)) <= 0.92  # measured 0.859


def test_resume_with_the_window_samples(appearing):
    from hsmc import Learner

    ref = run(appearing)
    lr = Learner(reread_window=True)
    for i in range(0, 9000, 100):
        lr.learn_many(appearing.motor[i : i + 100], appearing.sensor[i : i + 100])
    again = Learner.from_snapshot(lr.snapshot())
    np.testing.assert_array_equal(again.window.ordered_points(), lr.window.ordered_points())
    for i in range(9000, len(appearing.motor), 100):
        again.learn_many(appearing.motor[i : i + 100], appearing.sensor[i : i + 100])
    np.testing.assert_array_equal(again.window.ordered()[0], ref.window.ordered()[0])
    np.testing.assert_array_equal(again.protos.centers, ref.protos.centers)


def test_damaged_window_samples_are_a_clear_error(appearing):
    from hsmc import Learner

    lr = Learner(reread_window=True)
    for i in range(0, 3000, 100):
        lr.learn_many(appearing.motor[i : i + 100], appearing.sensor[i : i + 100])
    state = lr.state_dict()
    state["window.points"] = state["window.points"][:-1]
    with pytest.raises(ValueError, match="window.points"):
        Learner.from_state(state)
    state = lr.state_dict()  # samples in a snapshot whose config does not keep them: the
    state["meta"]["config"]["reread_window"] = False  # first batch would fail, not load
    with pytest.raises(ValueError, match="window.points"):
        Learner.from_state(state)
    state = lr.state_dict()
    del state["window.points"]  # a snapshot from before the window kept its samples
    old = Learner.from_state(state)
    assert old.window.points is None
    old.learn_many(appearing.motor[3000:3200], appearing.sensor[3000:3200])  # still runs
