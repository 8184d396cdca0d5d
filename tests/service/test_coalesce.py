"""Queued messages of an agent learned as one group, and agents that wait for their
re-clustering job while the others go on, give exactly what one ``process`` call per
message gives: the same published bytes, the same events, the same counters (no zenoh
here; the live path runs the same ``LearnerService.serve``)."""

from __future__ import annotations

import json
import threading
from concurrent.futures import Future
from typing import Any

import numpy as np

from hsmc import wire
from hsmc.core.learner import Learner
from hsmc.events import CHANGE_DETECTED
from hsmc.service.coalesce import job_running, process_many
from hsmc.service.learner_service import LearnerService
from hsmc.service.processor import AgentProcessor
from hsmc.sim.wall import WallWorld, WorldConfig, parse_phases, preset
from hsmc.types import SampleBatch

SMALL = dict(n_prototypes=24, warmup=200, block=50, window=1500, first_recluster=400,
             recluster_every=600, apply_delay=100, k_max=6)
P = wire.SAMPLES_PROTOBUF


def _messages(n: int, seed: int = 0) -> list[tuple[bytes, str]]:
    """Messages of 1-6 samples, with a malformed one, a seq gap, a reorder, a JSON one
    and one of other dimensions among them."""
    c = WallWorld(preset("translate5"), seed=seed).step(n)
    rng = np.random.default_rng(seed)
    out, i = [], 0
    while i < n:
        k = int(rng.integers(1, 7))
        sl = slice(i, i + k)
        seq = c.seq[sl] + (5 if i > n // 2 else 0)  # a gap half-way
        out.append((wire.encode_samples(SampleBatch(seq, c.t[sl], c.motor[sl],
                                                    c.sensor[sl])), P))
        i += k
    out.insert(40, (b"\x00garbage", P))
    out.insert(90, (json.dumps({"seq": 1, "t": 0.0, "motor": [0.1, 0.2],
                                "sensor": [1.0]}).encode(), wire.JSON_ENCODING))
    m = out[120]
    out.insert(121, m)  # a replayed message: reordered samples
    c2 = WallWorld(preset("translate5"), seed=seed).step(3)
    out.insert(150, (wire.encode_samples(SampleBatch(c2.seq + 2**25, c2.t, c2.motor,
                                                     c2.sensor)), P))  # an episode
    return out


def _same(a: list[Any], b: list[Any]) -> None:
    """Same bytes and events per message. A detected change is an exception: the
    learner's own "sample" of it is where its internal block began (it depends on how
    the stream is cut, in the library too), so it is compared without that field."""
    assert len(a) == len(b)
    changes: list[list[dict[str, Any]]] = [[], []]
    for x, y in zip(a, b, strict=True):
        assert x.parts == y.parts and x.encoding == y.encoding
        for side, res in zip(changes, (x, y), strict=True):
            side += [{**e, "sample": None} for e in res.events if e["kind"] == CHANGE_DETECTED]
        assert ([e for e in x.events if e["kind"] != CHANGE_DETECTED]
                == [e for e in y.events if e["kind"] != CHANGE_DETECTED])
    assert changes[0] == changes[1]


def test_grouped_messages_equal_one_call_each() -> None:
    msgs = _messages(5000)
    one = AgentProcessor("r1", Learner(**SMALL))
    ref = [one.process(p, e) for p, e in msgs]
    many = AgentProcessor("r1", Learner(**SMALL))
    got, rng, i = [], np.random.default_rng(1), 0
    while i < len(msgs):
        k = int(rng.integers(1, 60))
        res, done = process_many(many, msgs[i:i + k])
        assert done == len(msgs[i:i + k])
        got += res
        i += k
    _same(ref, got)
    assert one.counters == many.counters
    assert one.counters.malformed == 2 and one.counters.reordered and one.counters.gaps
    assert many.learner.snapshot() == one.learner.snapshot()


class Gate:
    """An executor whose jobs run when the test opens the gate (a re-clustering that
    takes as long as the test wants)."""

    def __init__(self) -> None:
        self.jobs: list[tuple[Future, Any, tuple, dict]] = []
        self.lock = threading.Lock()
        self.open = False  # once open, jobs run at submission

    def submit(self, fn: Any, *args: Any, **kw: Any) -> Future:
        fut: Future = Future()
        with self.lock:
            if not self.open:
                self.jobs.append((fut, fn, args, kw))
                return fut
        fut.set_result(fn(*args, **kw))
        return fut

    def run_all(self, open_: bool = False) -> None:
        with self.lock:
            jobs, self.jobs, self.open = self.jobs, [], self.open or open_
        for fut, fn, args, kw in jobs:
            fut.set_result(fn(*args, **kw))


class Pub:
    def __init__(self) -> None:
        self.out: list[bytes] = []

    def put(self, payload: bytes, **_: Any) -> None:
        self.out.append(payload)

    def undeclare(self) -> None:
        pass


def _service(gate: Gate, agents: list[str]) -> LearnerService:
    svc = LearnerService(None, lambda a: Learner(executor=gate, **SMALL))
    for a in agents:
        svc.agents.get(a)
        svc._pubs[a] = (Pub(), Pub(), Pub())
    return svc


def test_an_agent_waiting_for_its_job_holds_its_messages_and_the_others_go_on() -> None:
    gate = Gate()
    svc = _service(gate, ["slow", "fast"])
    slow = [("samples", "hsmc/slow/samples", p, e) for p, e in _messages(3000, seed=2)]
    fast = [("samples", "hsmc/fast/samples", p, e) for p, e in _messages(3000, seed=3)]
    fast_lr = svc.processors["fast"].learner
    i = 0
    while not svc._held:  # until slow waits for its first job
        assert i < len(slow), "the slow agent never waited for its job"
        svc.serve(slow[i:i + 7])
        i += 7
    assert "slow" in svc._held and job_running(svc.processors["slow"].learner)
    before = len(svc._pubs["slow"][0].out)
    for j in range(0, len(fast), 7):  # fast keeps going (its own jobs run at once)
        svc.serve(fast[j:j + 7])
        svc.serve(slow[i:i + 1])  # and slow's new messages queue behind its held ones
        i += 1
        for job in list(gate.jobs):
            fut, fn, args, kw = job
            if fut is not svc.processors["slow"].learner.pending["future"]:
                gate.jobs.remove(job)
                fut.set_result(fn(*args, **kw))
    assert fast_lr.n_samples == svc.processors["fast"].counters.samples > 2900
    assert len(svc._pubs["slow"][0].out) == before  # slow learned nothing meanwhile
    gate.run_all()
    svc._release_done()
    while i < len(slow):
        svc.serve(slow[i:i + 7])
        i += 7
        gate.run_all()
        svc._release_done()
    assert not svc._held
    for agent, items in (("slow", slow), ("fast", fast)):  # as if learned one by one
        ref = AgentProcessor(agent, Learner(**SMALL))
        want = [part for _, _, p, e in items for part in ref.process(p, e).parts]
        assert svc._pubs[agent][0].out == want
        assert svc.processors[agent].counters == ref.counters


def test_shutdown_learns_or_counts_the_held_messages() -> None:
    gate = Gate()
    svc = _service(gate, ["r1"])
    items = [("samples", "hsmc/r1/samples", p, e) for p, e in _messages(3000, seed=4)]
    i = 0
    while not svc._held:
        assert i < len(items), "the agent never waited for its job"
        svc.serve(items[i:i + 5])
        i += 5
    svc._hold("r1", items[i:])
    pubs = svc._pubs["r1"][0]
    threading.Timer(0.2, gate.run_all, (True,)).start()  # the job finishes while we shut down
    svc.shutdown()
    assert not svc._held
    ref = AgentProcessor("r1", Learner(**SMALL))
    want = [part for _, _, p, e in items for part in ref.process(p, e).parts]
    assert pubs.out == want
    assert svc.processors["r1"].counters == ref.counters


def test_a_group_that_spans_the_warm_up_is_cut_before_the_first_partition() -> None:
    """During the warm-up the learner holds samples that are not transitions yet; when it
    ends they all become transitions at once, so a group begun in the warm-up could reach
    the first trigger and its partition inside one call, and its warm-up messages listed
    that partition's contexts (seen live when a loaded service fell behind)."""
    c = WallWorld(preset("translate5"), seed=0).step(2000)
    cuts = [0, *range(300, 2001, 100)]  # a first message deep into the warm-up
    msgs = [(wire.encode_samples(SampleBatch(c.seq[a:b], c.t[a:b], c.motor[a:b],
                                             c.sensor[a:b])), P)
            for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
    cfg = {**SMALL, "warmup": 400}  # the warm-up ends at about the first trigger
    one = AgentProcessor("r1", Learner(**cfg))
    ref = [one.process(p, e) for p, e in msgs]
    many = AgentProcessor("r1", Learner(**cfg))
    got = process_many(many, msgs[:1])[0] + process_many(many, msgs[1:])[0]
    _same(ref, got)
    assert many.learner.version > 0  # the group did run into partitions


def test_a_group_is_cut_before_a_change_can_take_effect_inside_it() -> None:
    """A change detected inside a group triggers its job ``change_delay`` transitions
    later and that job takes effect soon after, with no trigger or pending job to say so
    beforehand; a group must end before the soonest such job could apply, or its first
    messages would list that partition's contexts."""
    cfg = {**SMALL, "change_delay": 100, "recall_delay": 0}
    world = WorldConfig(phases=parse_phases("3000:0,1;5000:0-4"))  # walls 2-4 appear
    c = WallWorld(world, seed=0).step(8000)
    msgs = [(wire.encode_samples(SampleBatch(c.seq[a:a + 100], c.t[a:a + 100],
                                             c.motor[a:a + 100], c.sensor[a:a + 100])), P)
            for a in range(0, 8000, 100)]
    one = AgentProcessor("r1", Learner(**cfg))
    ref = [one.process(p, e) for p, e in msgs]
    assert any(e["kind"] == CHANGE_DETECTED for r in ref[30:] for e in r.events)
    many = AgentProcessor("r1", Learner(**cfg))
    got = process_many(many, msgs[:30])[0] + process_many(many, msgs[30:])[0]
    _same(ref, got)
