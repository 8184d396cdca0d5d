"""The open world: schedules of configurations, one- and two-wall worlds, change
detection, novel prototypes, the anytime schedule, and the metrics that score them. Each
mechanism keeps the learner deterministic and snapshot-exact."""

import numpy as np
import pytest

from hsmc import Learner, LearnerConfig
from hsmc.evaluation import openworld
from hsmc.evaluation.metrics import adjusted_rand
from hsmc.sim.wall import WallWorld, WorldConfig, parse_phases, preset


def feed(lr, chunk, batch=100, start=0, stop=None):
    stop = len(chunk) if stop is None else stop
    return [lr.learn_many(chunk.motor[i : min(i + batch, stop)],
                          chunk.sensor[i : min(i + batch, stop)])
            for i in range(start, stop, batch)]


def top(ests):
    return np.vstack([e.contexts for e in ests])[:, -1]


def test_one_wall_is_one_context_and_two_walls_are_two():
    one = WallWorld(preset("translate1"), seed=1).step(16000)
    est = feed(Learner(), one)
    lab = top(est)[8000:]
    assert openworld.largest_share(lab) >= 0.98  # measured 1.0 (5 seeds, 60 000 steps)
    two = WallWorld(preset("translate2"), seed=1).step(16000)
    lab = top(feed(Learner(), two))
    assert adjusted_rand(two.config[8000:], lab[8000:]) >= 0.95  # measured 0.999-1.0


def test_first_partition_soon_after_the_warm_up():
    c = WallWorld(preset("translate5"), seed=2).step(6000)
    lab = top(feed(Learner(), c))
    assert lab[3000] >= 0  # the first partition is in effect by 3 000 samples
    assert adjusted_rand(c.config[4000:6000], lab[4000:6000]) >= 0.9  # measured 1.0


CHANGE = dict(phases=parse_phases("8000:0,1;12000:2,3,4"))


@pytest.fixture(scope="module")
def changing():
    return WallWorld(WorldConfig(**CHANGE), seed=0).step(20000)


def test_a_change_of_the_world_is_detected_and_new_walls_get_prototypes(changing):
    lr = Learner()
    feed(lr, changing, stop=8000)
    lr.pop_events()
    feed(lr, changing, start=8000)
    ev = lr.pop_events()
    kinds = [e["kind"] for e in ev]
    assert "change_detected" in kinds and "new_states" in kinds
    first = min(e["sample"] for e in ev if e["kind"] == "change_detected")
    assert first < 8000 + 3000  # measured: within a few hundred samples
    moved = sum(len(e["states"]) for e in ev if e["kind"] == "new_states")
    assert moved >= 20  # the new walls got states of their own


def test_without_the_detector_nothing_is_detected(changing):
    lr = Learner(change_threshold=0.0, novelty=0.0)
    feed(lr, changing)
    kinds = {e["kind"] for e in lr.pop_events()}
    assert "change_detected" not in kinds and "new_states" not in kinds


@pytest.mark.parametrize("cut", [8600, 10800])
def test_resume_through_growth_and_a_pending_change(changing, cut):
    ref = Learner()
    a = feed(ref, changing, batch=100)
    lr = Learner()
    b1 = feed(lr, changing, batch=37, stop=cut)
    assert lr.pending is not None and lr.pending["recent"]  # a change-triggered job waits
    again = Learner.from_snapshot(lr.snapshot())
    b2 = feed(again, changing, batch=100, start=cut)
    got = np.concatenate([np.vstack([e.contexts for e in b1]),
                          np.vstack([e.contexts for e in b2])])
    np.testing.assert_array_equal(got, np.vstack([e.contexts for e in a]))
    assert again.protos.moved == ref.protos.moved > 0


def test_configurable_and_validated():
    with pytest.raises(ValueError, match="change_delay"):
        LearnerConfig(change_delay=10)
    with pytest.raises(ValueError, match="novelty"):
        LearnerConfig(novelty=-1.0)


def test_context_memory_recognizes_a_returning_signature_and_forgets_the_oldest():
    from hsmc.core.memory import ContextMemory, signature, similarity

    rng = np.random.default_rng(0)
    centers = np.column_stack([np.linspace(-1, 1, 60), np.r_[np.ones(30), 3 * np.ones(30)]])
    near = np.r_[rng.random(30), np.zeros(30)]  # occupancy on the first curve
    far = np.r_[np.zeros(30), rng.random(30)]
    scale, width = np.ones(2), 0.1
    a, b = signature(near, centers), signature(far, centers)
    assert similarity(a, a, scale, width) == pytest.approx(1.0)
    assert similarity(a, b, scale, width) < 1e-6
    moved = signature(near, centers + [0.005, 0.0])  # prototypes drifted a little
    assert similarity(a, moved, scale, width) > 0.9
    mem = ContextMemory(capacity=2)
    mem.store(7, a)
    mem.store(9, b)
    assert mem.recall(moved, scale, width) == 7 and mem.ids == [9]  # taken back out
    assert mem.recall(moved, scale, width) is None  # nothing like it left
    mem.store(1, a)
    mem.store(2, a)  # over capacity: the oldest (9) is forgotten
    assert mem.ids == [1, 2]
    again = ContextMemory(capacity=2)
    again.load_state(mem.state_dict())
    assert again.ids == [1, 2]
    np.testing.assert_allclose(again.sigs[0].points, mem.sigs[0].points)
    with pytest.raises(ValueError):
        again.load_state({"ids": np.zeros(3, int), "points": np.zeros((2, 4, 2)),
                          "weights": np.zeros((2, 4))})


def test_window_remap_collapses_runs_and_keeps_only_valid_states():
    from hsmc.core.window import TransitionWindow

    w = TransitionWindow(5)
    w.extend(np.array([1, 2, 3, 2, 1, 4, 3]), np.arange(7))  # holds 3 2 1 4 3
    w.remap({4: 1})  # 3 2 1 1 3 -> 3 2 1 3
    s, lab = w.ordered()
    np.testing.assert_array_equal(s, [3, 2, 1, 3])
    np.testing.assert_array_equal(lab, [2, 3, 4, 6])
    assert w.last == 3 and (s >= 0).all()
    w.extend(np.array([5, 6]), np.array([7, 8]))
    np.testing.assert_array_equal(w.ordered()[0], [2, 1, 3, 5, 6])


def test_resume_with_remembered_contexts():
    cfg = WorldConfig(distances=(1.0, 1.5, 2.0, 2.5),
                      phases=parse_phases("12000:0,1;16000:2,3;12000:0,1"))
    c = WallWorld(cfg, seed=0).step(34000)
    lr = Learner(**SMALL)
    feed(lr, c, stop=30000)
    assert lr.memory.ids  # walls 0 and 1 left the window and are remembered
    again = Learner.from_snapshot(lr.snapshot())
    a = np.vstack([e.contexts for e in feed(lr, c, start=30000)])
    b = np.vstack([e.contexts for e in feed(again, c, start=30000)])
    np.testing.assert_array_equal(a, b)
    assert again.memory.ids == lr.memory.ids
    assert lr.pop_events() == again.pop_events()  # returned contexts announced alike


def test_a_change_job_takes_effect_after_its_own_delay(changing):
    """A re-clustering that a detected change triggered takes effect change_apply_delay
    transitions after its trigger, a scheduled one apply_delay after (early in a stream
    both are at most early_apply_share of the stream so far), both at fixed transition
    counts."""
    lr = Learner(change_apply_delay=700)
    delays, seen = {}, None
    for i in range(0, len(changing), 100):
        lr.learn_many(changing.motor[i : i + 100], changing.sensor[i : i + 100])
        pend = lr.pending
        if pend is not None and pend["trigger"] != seen:
            seen = pend["trigger"]
            delays[seen] = (pend["recent"] is not None, pend["apply_at"] - seen)
    full = lr.config.apply_delay

    def early(t: int) -> int:
        return int(t * lr.config.early_apply_share)

    change = [(t, d) for t, (is_change, d) in delays.items() if is_change]
    scheduled = [(t, d) for t, (is_change, d) in delays.items() if not is_change]
    assert len(change) >= 3 and all(d == min(700, early(t)) for t, d in change)
    assert any(d == 700 < min(full, early(t)) for t, d in change)  # without it: apply_delay
    assert scheduled and all(d == min(full, early(t)) for t, d in scheduled)


RETURN = WorldConfig(distances=(1.0, 1.5, 2.0, 2.5),
                     phases=parse_phases("12000:0,1;16000:2,3;12000:0,1"))
SMALL = dict(window=10000, recluster_every=3000,  # walls 0, 1 leave the window in phase 2
             early_apply_share=0.25)  # the timings these tests were measured with
# The memory's mechanisms on their own, with the flat switch weights: with the succession
# matrix (the default) this world's change detector fires 600 samples before the return
# and the return falls into that change's scheduled job, so the recall path below is not
# taken here (the returned walls get their old ids at sample 33 700 against 33 600).
# Nor the nearly disjoint manifolds (near_cut): they find walls 0, 1 apart sooner and the
# run takes another path (the recall test's span: ARI 0.351, not 0.820; the ARI of the
# last 9 000 samples 0.55 -> 0.90), on which the look at the memory is not taken either.
# the first version's vocabulary too: with moved prototypes at the median usage and the
# window re-read, walls 0 and 1 keep their states through phase 2 of this planted world
# and the contexts in effect see the return at once, so the look is not needed there
# And a change's job taking effect after apply_delay, as before change_apply_delay's
# default of 1 000: sooner, phase 2's change jobs land before the memory is filled, and
# their seeds and looks come before the return
FLAT = dict(SMALL, follow_mix=None, near_cut=0.0, moved_usage="one", reread_window=False,
            change_apply_delay=None)


@pytest.fixture(scope="module")
def returning():
    return WallWorld(RETURN, seed=0).step(40000)


def _jobs(lr, chunk, batch=100):
    """Feed ``chunk``; (trigger, recent, delay) of each job, the transition count at the
    return (sample 28 000) and the level-1 ids."""
    jobs, seen, ests, at_return = [], None, [], None
    for i in range(0, len(chunk), batch):
        ests.append(lr.learn_many(chunk.motor[i : i + batch], chunk.sensor[i : i + batch]))
        if at_return is None and lr.n_samples >= 28000:
            at_return = lr.n_transitions
        pend = lr.pending
        if pend is not None and pend["trigger"] != seen:
            seen = pend["trigger"]
            jobs.append((seen, pend["recent"], pend["apply_at"] - seen))
    return jobs, at_return, np.vstack([e.contexts for e in ests])[:, 0]


def test_a_change_back_to_a_remembered_context_is_reclustered_sooner(returning):
    """recall_delay transitions after a detected change the learner compares the data
    since the change with its memory: back on remembered walls it re-clusters then and
    the partition takes effect recall_apply_delay later; in phase 2 (new walls, not
    remembered ones) the same look keeps the slower path."""
    lr = Learner(**FLAT)
    jobs, at_return, l1 = _jobs(lr, returning)
    fast = [(t, r, d) for t, r, d in jobs if r == 800 and d == 1000]
    assert len(fast) == 1 and fast[0][0] > at_return  # only after the return
    assert all(d == 2000 for t, r, d in jobs if t < at_return and t > 8000)
    off_lr = Learner(**FLAT, recall_delay=0)
    _, _, off = _jobs(off_lr, returning)
    span = slice(29500, 33500)  # the returned walls' first 4 000 samples after + 1 500
    got = adjusted_rand(returning.config[span], l1[span])
    assert got >= 0.75  # measured 0.820
    assert got >= adjusted_rand(returning.config[span], off[span]) + 0.15  # 0.562

    def back(learner):
        return min(e["sample"] for e in learner.pop_events() if e["kind"] == "context_returned")
    assert back(lr) < back(off_lr)  # its old id, sooner: measured 33 600 against 34 100


def test_resume_with_a_pending_look_at_the_memory(returning):
    ref = np.vstack([e.contexts for e in feed(Learner(**FLAT), returning)])
    lr = Learner(**FLAT)
    first = feed(lr, returning, batch=37, stop=28400)
    assert lr.recall_at > lr.n_transitions  # the look is pending
    again = Learner.from_snapshot(lr.snapshot())
    rest = feed(again, returning, start=28400)
    got = np.vstack([e.contexts for e in first + rest])
    np.testing.assert_array_equal(got, ref)


def _seeded_jobs(lr, chunk, batch=100):
    """Feed ``chunk``; (trigger, seeds, remembered ids then) of every job given memory
    seeds, and the level-1 ids."""
    jobs, seen, ests = [], None, []
    for i in range(0, len(chunk), batch):
        ests.append(lr.learn_many(chunk.motor[i : i + batch], chunk.sensor[i : i + batch]))
        pend = lr.pending
        if pend is not None and pend["trigger"] != seen:
            seen = pend["trigger"]
            if pend["seeds"] is not None:
                jobs.append((seen, pend["seeds"], list(lr.memory.ids)))
    return jobs, np.vstack([e.contexts for e in ests])[:, 0]


def test_memory_seeds_give_the_returned_walls_to_their_remembered_contexts(returning):
    """After a detected change the job also tries the contexts in effect with the
    transitions since the change that land where a remembered context lived given back
    to it. Only the return brings such seeds, they cover the returned walls' share of
    the data since the change, and they name exactly the two walls' phase-1 contexts."""
    lr = Learner(**FLAT)
    jobs, l1 = _seeded_jobs(lr, returning)
    at_return = 28000
    phase1 = {int(np.bincount(l1[6000:12000][returning.config[6000:12000] == w]).argmax())
              for w in (0, 1)}
    assert jobs and all(t > 0.9 * at_return for t, _, _ in jobs)  # transitions < samples
    for _, seeds, ids in jobs:
        assert (seeds >= 0).mean() >= 0.45  # measured 0.812 and 0.541
        assert {ids[s] for s in seeds[seeds >= 0]} == phase1
    off, _ = _seeded_jobs(Learner(**FLAT, recall_seeds=False), returning)
    assert not off


def test_resume_with_a_pending_memory_seeded_job(returning):
    ref = np.vstack([e.contexts for e in feed(Learner(**SMALL), returning)])
    lr = Learner(**SMALL)
    first, i = [], 0
    while i < len(returning):  # until a job with memory seeds is waiting
        first.append(lr.learn_many(returning.motor[i : i + 53], returning.sensor[i : i + 53]))
        i += 53
        if lr.pending is not None and lr.pending["seeds"] is not None:
            break
    assert i < len(returning)
    bad = lr.state_dict()
    bad["pending.seeds"] = np.full(len(bad["pending.seeds"]), lr.config.memory + 5)
    with pytest.raises(ValueError, match="pending.seeds"):
        Learner.from_state(bad)  # a damaged seed names the field
    again = Learner.from_snapshot(lr.snapshot())
    np.testing.assert_array_equal(again.pending["seeds"], lr.pending["seeds"])
    rest = feed(again, returning, start=i)
    np.testing.assert_array_equal(np.vstack([e.contexts for e in first + rest]), ref)


def test_a_young_context_and_a_remembered_one_that_choose_each_other_by_far():
    from hsmc.core.memory import LOOSE, ContextMemory, signature, similarity

    rng = np.random.default_rng(0)
    x = np.linspace(-1, 1, 30)
    centers = np.vstack([np.column_stack([x, np.full(30, y)]) for y in (1.0, 3.0, 5.0)])
    z, scale, width = np.zeros(30), np.ones(2), 0.1
    first, second = rng.random(30), rng.random(30)
    a, b = signature(np.r_[first, z, z], centers), signature(np.r_[z, second, z], centers)
    half = np.r_[first[:15], np.zeros(15)]
    # a returning context's first look: half of it where it lived, half not yet
    young = signature(np.r_[half, z, np.r_[np.zeros(15), 0.9 * rng.random(15)]], centers)
    between = signature(np.r_[half, np.r_[np.zeros(15), second[15:]], z], centers)
    far = signature(np.r_[z, z, rng.random(30)], centers)
    s = similarity(young, a, scale, width)
    assert LOOSE <= s < 0.6 and similarity(young, b, scale, width) < 0.05, s
    mem = ContextMemory()
    mem.store(7, a)
    mem.store(9, b)
    assert mem.take(young, scale, width) is None  # below the memory's threshold
    assert mem.take_mutual([between, far], scale, width) == [None, None]  # no clear choice
    assert mem.take_mutual([young, young], scale, width) == [None, None]  # one for two
    got = mem.take_mutual([far, young], scale, width)
    assert got[0] is None and got[1][0] == 7 and mem.ids == [9]
