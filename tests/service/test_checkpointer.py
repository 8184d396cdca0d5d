"""Incremental checkpoints: only agents that learned are written, within a time budget,
and the index always names a snapshot together with the stream state of its moment."""

import json
import time

from hsmc.service.checkpoint import INDEX, Checkpointer, load_checkpoint


class _Learner:
    def __init__(self) -> None:
        self.n_samples = 0

    def save(self, path) -> None:
        time.sleep(0.02)  # a snapshot takes time
        path.write_bytes(b"snapshot at %d" % self.n_samples)


class _Proc:
    def __init__(self) -> None:
        self.learner = _Learner()

    def stream_state(self) -> dict:
        return {"last_seq": self.learner.n_samples - 1}


def test_checkpoints_are_incremental_bounded_and_consistent(tmp_path):
    procs = {f"r{i}": _Proc() for i in range(20)}
    for p in procs.values():
        p.learner.n_samples = 100
    ck = Checkpointer(tmp_path)
    assert ck.step(procs, budget_s=0.05) < 20  # a pass stops at its budget
    while ck.dirty(procs):
        ck.step(procs, budget_s=0.05)
    assert ck.step(procs, budget_s=0.05) == 0  # nothing learned: nothing written
    procs["r3"].learner.n_samples = 250
    assert ck.dirty(procs) == ["r3"] and ck.step(procs) == 1
    entries = load_checkpoint(tmp_path)
    assert set(entries) == set(procs)
    path, state = entries["r3"]
    assert open(path, "rb").read() == b"snapshot at 250" and state["last_seq"] == 249
    files = sorted(p.name for p in tmp_path.iterdir())
    assert len(files) == 21 and INDEX in files  # the replaced snapshot of r3 is gone
    index = json.loads((tmp_path / INDEX).read_text())
    assert all(e["learner"] in files for e in index["agents"].values())
