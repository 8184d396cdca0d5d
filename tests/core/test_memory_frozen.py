"""A remembered context found again in data from before it left keeps the signature it
was remembered by: that data has since been re-read onto prototypes that moved to other
regions, and a signature taken from it drifts from the context it was."""

import numpy as np

from hsmc import Learner
from hsmc.core import recall
from hsmc.core.memory import ContextMemory, signature
from hsmc.evaluation import openworld
from hsmc.sim.wall import WallWorld, WorldConfig, parse_phases

UW2 = "20000:0,2;40000:1,3,4;20000:0,2"  # walls 0 and 2, then 1, 3, 4, then 0 and 2 again


def test_memory_keeps_when_each_context_left():
    centers = np.column_stack([np.linspace(-1, 1, 20), np.zeros(20)])
    a, b = signature(np.r_[np.ones(10), np.zeros(10)], centers), \
        signature(np.r_[np.zeros(10), np.ones(10)], centers)
    mem = ContextMemory(capacity=2)
    mem.store(7, a, 100)
    mem.store(9, b, 250)
    mem.store(4, a, 300)  # over capacity: 7 is forgotten, with its time
    assert mem.ids == [9, 4] and mem.retired_at == [250, 300]
    again = ContextMemory(capacity=2)
    again.load_state(mem.state_dict())
    assert again.retired_at == [250, 300]
    got = again.take(b, np.ones(2), 0.1)
    assert got is not None and got[0] == 9 and got[2] == 250 and again.retired_at == [300]
    old = {k: v for k, v in mem.state_dict().items() if k != "retired_at"}  # older snapshot
    older = ContextMemory()
    older.load_state(old)
    assert older.retired_at == [0, 0]  # unknown: such a context is never frozen


def _wall2_id(monkeypatch, freeze: bool) -> tuple[int | None, int | None]:
    """Wall 2's most frequent level-1 id in phase 1 and after its return (from 3 000
    samples on), seed 3 (traced: the context split out again at sample 34 700)."""
    if not freeze:
        monkeypatch.setattr(recall, "_before", lambda when, at: False)
    c = WallWorld(WorldConfig(phases=parse_phases(UW2)), seed=3).step(80000)
    lr = Learner()
    ctx = np.concatenate([lr.learn_many(c.motor[i:i + 100], c.sensor[i:i + 100]).contexts[:, 0]
                          for i in range(0, 80000, 100)])
    first = ctx[:20000][c.config[:20000] == 2]
    back = ctx[63000:][c.config[63000:] == 2]
    mode = openworld._mode
    return mode(first), mode(back)


def test_a_context_found_again_in_old_data_keeps_its_signature(monkeypatch):
    # measured: id 3 in phase 1 and after the return; without freezing id 10 after it
    # (the signature taken 550 prototype moves later met the returning wall at 0.467,
    # the first one at 0.692)
    before, after = _wall2_id(monkeypatch, freeze=True)
    assert before == after, (before, after)
    monkeypatch.undo()
    before, after = _wall2_id(monkeypatch, freeze=False)
    assert before != after, (before, after)


def test_a_snapshot_from_before_the_retirement_times_still_loads():
    from hsmc.sim.wall import WallWorld as World

    cfg = WorldConfig(distances=(1.0, 1.5, 2.0, 2.5),
                      phases=parse_phases("12000:0,1;16000:2,3;12000:0,1"))
    c = World(cfg, seed=0).step(30000)
    lr = Learner(window=10000, recluster_every=3000, early_apply_share=0.25)  # as measured
    for i in range(0, 30000, 100):
        lr.learn_many(c.motor[i:i + 100], c.sensor[i:i + 100])
    state = lr.state_dict()
    assert len(state["memory.ids"]) and (state["memory.retired_at"] > 0).all()
    older = {k: v for k, v in state.items() if not k.endswith(".retired_at")}
    again = Learner.from_state(older)  # the previous version's snapshot: no times
    assert again.memory.ids == lr.memory.ids and again.memory.retired_at == [0, 0]
    assert not again.frozen
