"""Issue 11, the stream layer without zenoh: hostile payloads are counted malformed and
never disable an agent, seq is bounded, restarts are episodes, agents are bounded,
replies are bounded, truth is generic and bad truth counted, shutdown loss is counted."""

from __future__ import annotations

import json
import queue

import numpy as np
import pytest

from hsmc import wire
from hsmc.core.estimate import Estimate
from hsmc.core.learner import Learner
from hsmc.service.processor import MAX_SEQ_JUMP, AgentProcessor, Agents
from hsmc.sim.wall import WallWorld, preset
from hsmc.types import SampleBatch

SMALL = dict(n_prototypes=24, warmup=200, block=50, window=1500, first_recluster=400,
             recluster_every=600, apply_delay=100, k_max=6)
J = wire.JSON_ENCODING


def _sample(seq, m=0.1, s=1.0) -> bytes:
    return json.dumps({"seq": seq, "t": 0.0, "motor": [m], "sensor": [s]}).encode()


def _batches(n: int, seed: int = 0, batch: int = 50, start: int = 0):
    c = WallWorld(preset("translate5"), seed=seed).step(n)
    for i in range(0, n, batch):
        sl = slice(i, i + batch)
        yield wire.encode_samples(SampleBatch(c.seq[sl] + start, c.t[sl], c.motor[sl],
                                              c.sensor[sl]))


def _proc() -> AgentProcessor:
    return AgentProcessor("r1", Learner(**SMALL))


HOSTILE = [
    b'{"seq": 1, "t": 0, "motor": [1' + b"0" * 400 + b'], "sensor": [1]}',  # 10^400
    b'{"seq": 1, "t": 0, "motor": ' + b"[" * 100_000 + b"]" * 100_000 + b', "sensor": [1]}',
    b"[" * 100_000 + b"]" * 100_000,
    b'{"seq": 1, "t": 0, "motor": ["1.5"], "sensor": [1]}',  # defect 22
    b'{"seq": 1, "t": 0, "motor": [true], "sensor": [1]}',
    b'{"seq": 1, "t": 0, "motor": [1, true], "sensor": [1, 2]}',
    json.dumps({"seq": 1, "t": 0, "motor": [1], "sensor": [1]}).encode("utf-16"),
    b'{"seq": 9223372036854775807, "t": 0, "motor": [1], "sensor": [1]}',  # defect 15
    b'{"seq": 9223372036854775808, "t": 0, "motor": [1], "sensor": [1]}',
    b'{"seq": 1e300, "t": 0, "motor": [1], "sensor": [1]}',
    b'{"seq": -9223372036854775808, "t": 0, "motor": [1], "sensor": [1]}',
    b'{"seq": "3", "t": 0, "motor": [1], "sensor": [1]}',
    b'{"seq": true, "t": 0, "motor": [1], "sensor": [1]}',
]


@pytest.mark.parametrize("payload", HOSTILE, ids=range(len(HOSTILE)))
def test_hostile_payload_is_one_malformed_event(payload):
    """Defects 13, 15, 22: a ValueError from the decoder, counted as malformed."""
    with pytest.raises(ValueError):
        wire.decode_samples(payload, J)
    p = _proc()
    res = p.process(payload, J)
    assert res.batch is None and p.counters.malformed == 1


def test_protobuf_seq_outside_range_is_malformed():
    for seq in (2**63 - 1, -1, -(2**63), wire.SEQ_MAX + 1):
        b = SampleBatch(np.array([seq]), np.zeros(1), np.zeros((1, 1)), np.ones((1, 1)))
        with pytest.raises(ValueError, match="seq"):
            wire.decode_samples(wire.encode_samples(b), wire.SAMPLES_PROTOBUF)


def test_mixed_hostile_stream_keeps_learning_every_valid_sample():
    """Defect 13: hostile payloads between valid batches never disable the agent."""
    p = _proc()
    learned = 0
    for i, payload in enumerate(_batches(2000)):
        res = p.process(payload, wire.SAMPLES_PROTOBUF)
        learned += len(res.batch)
        p.process(HOSTILE[i % len(HOSTILE)], J)
    assert learned == 2000 == p.counters.samples
    assert p.counters.malformed == 40


def test_looped_replay_is_one_episode_not_reorders():
    """Defect 2: seq back to the episode's start begins a new episode, reported once."""
    p = _proc()
    events = []
    for _ in range(3):
        for payload in _batches(600):
            events += p.process(payload, wire.SAMPLES_PROTOBUF).events
    assert p.counters.reordered == 0 and p.counters.gaps == 0
    assert p.counters.episodes == 2
    assert sum(e["kind"] == "episode" for e in events) == 2
    assert p.counters.samples == 1800


def test_reorders_within_an_episode_are_still_reordered():
    p = _proc()
    for s in (5, 6, 8, 7, 9):
        p.process(_sample(s), J)
    assert p.counters.reordered == 1 and p.counters.gaps == 1 and p.counters.episodes == 0


def test_one_huge_seq_cannot_poison_the_resume_point():
    """Defect 15: a seq far beyond the stream is a new episode, and after a resume the
    valid samples are learned, not skipped."""
    p = _proc()
    for payload in _batches(500):
        p.process(payload, wire.SAMPLES_PROTOBUF)
    p.process(_sample(wire.SEQ_MAX), J)  # a jump beyond MAX_SEQ_JUMP
    assert p.counters.episodes == 1 and p.counters.missing == 0
    state = json.loads(json.dumps(p.stream_state()))
    q = AgentProcessor("r1", Learner.from_snapshot(p.learner.snapshot()))
    q.restore_stream_state(state)
    for payload in _batches(600, seed=1, start=500):
        q.process(payload, wire.SAMPLES_PROTOBUF)
    assert q.counters.skipped == 0
    assert q.counters.samples == p.counters.samples + 600


def test_resume_still_skips_the_replayed_prefix():
    p = _proc()
    for payload in _batches(500):
        p.process(payload, wire.SAMPLES_PROTOBUF)
    q = AgentProcessor("r1", Learner.from_snapshot(p.learner.snapshot()))
    q.restore_stream_state(json.loads(json.dumps(p.stream_state())))
    for payload in _batches(800):
        q.process(payload, wire.SAMPLES_PROTOBUF)
    assert q.counters.skipped == 500 and q.counters.episodes == 0
    assert q.counters.samples == 800


@pytest.mark.parametrize("bad", [
    {"last_seq": 2**63 - 1}, {"last_seq": "7"}, {"dims": [0, 1]}, {"dims": "x"},
    {"counters": {"samples": -1}}, {"counters": {"nope": 1}}, {"counters": []},
    {"last_seq": 5, "episode_start": 9},
])
def test_damaged_stream_state_is_a_valueerror(bad):
    with pytest.raises(ValueError, match="stream"):
        _proc().restore_stream_state({"last_seq": 10, "dims": [1, 1], **bad})


def test_end_marker_counts_a_lost_tail():
    """Defect 1: the learner counts what the publisher says it sent and never arrived."""
    p = _proc()
    for s in range(10):
        p.process(_sample(s), J)
    assert p.end_of_stream(19)["behind"] == 10
    assert p.counters.missing == 0  # the tail may still come: counted when the stream closes
    assert p.close_stream() == 10
    assert p.counters.missing == 10 and p.counters.unlearned == 10
    p.end_of_stream(9)
    assert p.close_stream() == 0
    p.end_of_stream(9 + MAX_SEQ_JUMP + 1)
    assert p.close_stream() == 0  # not believable: ignored


def test_end_marker_overtaking_the_tail_counts_nothing():
    p = _proc()
    for s in range(10):
        p.process(_sample(s), J)
    p.end_of_stream(14)
    for s in range(10, 15):
        p.process(_sample(s), J)
    assert p.close_stream() == 0 and p.counters.missing == 0


def test_malformed_messages_create_no_agent_and_agents_are_capped():
    """Defect 18."""
    agents = Agents(lambda a: Learner(**SMALL), max_agents=3)
    for i in range(50):
        assert agents.admit(f"bad{i}", b"{nope", J) is None
    assert agents.processors == {}
    for i in range(5):
        proc = agents.admit(f"r{i}", _sample(0), J)
        assert (proc is not None) == (i < 3)
    assert agents.admit("r0", _sample(1), J) is not None  # known agents still served
    rep = agents.report(1.0)
    assert rep["refused"] == {"agents": 2, "messages": 2, "max_agents": 3}
    assert sum(rep["malformed_without_agent"].values()) == 50


def test_truth_is_generic_and_bad_truth_is_counted():
    """Defects 5 and 12."""
    seen = []

    class Sink:
        def on_truth(self, agent, truth, payload, encoding):
            seen.append(truth)

        def on_event(self, agent, ev):
            seen.append(ev)

    agents = Agents(lambda a: Learner(**SMALL), [Sink()])
    agents.admit("r1", _sample(0), J)
    assert agents.truth("r1", b'{"seq": 3, "config": 2}', J) is None
    assert agents.truth("r1", b'{"seq": [3, 4], "label": [1, 1], "room": ["a", "b"]}', J) is None
    assert [int(t.config[0]) for t in seen] == [2, 1] and np.isnan(seen[0].d).all()
    deep = b'{"seq": 1, "config": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"
    for bad in (deep, b'{"seq": 1}', b'{"seq": 1, "label": "x"}', b"[" * 100_000):
        ev = agents.truth("r1", bad, J)
        assert ev["kind"] == "malformed" and ev["channel"] == "truth"
    assert agents.processors["r1"].counters.truth_malformed == 4
    agents.truth("ghost", deep, J)  # no agent created by bad truth
    assert "ghost" not in agents.processors
    assert agents.report(1.0)["truth_malformed_without_agent"] == {"ghost": 1}


def test_protobuf_truth_without_d_and_phi():
    from hsmc.wire.proto import encode_fields

    payload = encode_fields("TruthBatch", {"seq": np.arange(3), "config": np.array([1, 1, 2])})
    t = wire.decode_truth(payload, wire.TRUTH_PROTOBUF)
    assert list(t.config) == [1, 1, 2] and np.isnan(t.phi).all()


def test_maximum_batch_reply_is_split_into_decodable_parts():
    """Defect 19: 100 000 samples x 120 contexts gives parts the decoders accept."""
    n, k = wire.MAX_BATCH, 120
    batch = SampleBatch(np.arange(n), np.zeros(n), np.zeros((n, 1)), np.zeros((n, 1)))
    post = np.full((n, k), 1.0 / k)
    est = Estimate(states=np.zeros(n, np.int64), contexts=np.zeros((n, 2), np.int64),
                   posterior=post, context_ids=np.arange(k), surprise=np.zeros(n),
                   version=np.zeros(n, np.int64))
    for enc in (wire.ESTIMATES_PROTOBUF,):
        parts = wire.encode_estimate_parts(batch, est, enc)
        assert len(parts) > 1
        seqs = []
        for sub, sub_est, payload in parts:
            assert len(payload) <= wire.MAX_REPLY_BYTES + 1024
            seqs.append(wire.decode_estimates(payload, enc)["seq"])
            assert len(sub_est.states) == len(sub)
        assert np.array_equal(np.concatenate(seqs), np.arange(n))


def test_json_reply_of_a_large_batch_is_split_too():
    n, k = 20_000, 60
    batch = SampleBatch(np.arange(n), np.zeros(n), np.zeros((n, 1)), np.zeros((n, 1)))
    est = Estimate(states=np.zeros(n, np.int64), contexts=np.zeros((n, 1), np.int64),
                   posterior=np.full((n, k), 1.0 / k), context_ids=np.arange(k),
                   surprise=np.zeros(n), version=np.zeros(n, np.int64))
    parts = wire.encode_estimate_parts(batch, est, J)
    assert len(parts) > 1 and all(len(p) <= wire.MAX_PAYLOAD_BYTES for _, _, p in parts)
    total = sum(len(wire.decode_estimates(p, J)["seq"]) for _, _, p in parts)
    assert total == n


def test_shutdown_counts_queued_samples_as_unlearned():
    """Defect 17: what is queued at shutdown counts by seq, not by message."""
    from hsmc.service.learner_service import LearnerService

    svc = LearnerService(None, lambda a: Learner(**SMALL))
    proc = svc.agents.get("r1")
    for payload in _batches(100, batch=10):
        proc.process(payload, wire.SAMPLES_PROTOBUF)
    for payload in _batches(300, batch=10, start=100):
        svc._q.put(("samples", "hsmc/r1/samples", payload, wire.SAMPLES_PROTOBUF))
    assert svc._count_unlearned() == 30
    assert proc.counters.unlearned == 300
    assert svc._drops == {"r1": 30}
    with pytest.raises(queue.Empty):
        svc._q.get_nowait()


def test_a_publisher_declares_its_motor_kind():
    """Issue 9: the first message's motor_kind sets the new agent's learner; another kind
    later is counted malformed with a reason, saying nothing is fine."""
    agents = Agents(lambda a: Learner(**SMALL))
    first = json.dumps({"seq": 0, "t": 0.0, "motor": [0.1], "sensor": [1.0],
                        "motor_kind": "command"}).encode()
    proc = agents.admit("arm1", first, J)
    assert proc.learner.config.motor == "command"
    assert proc.learner.config.n_prototypes == SMALL["n_prototypes"]  # the rest is kept
    assert proc.process(first, J).batch is not None
    assert proc.process(_sample(1), J).batch is not None  # unsaid: fine
    other = json.dumps({"seq": 2, "t": 0.0, "motor": [0.1], "sensor": [1.0],
                        "motor_kind": "position"}).encode()
    res = proc.process(other, J)
    assert res.batch is None and proc.counters.malformed == 1
    assert "motor_kind 'position'" in res.events[0]["reason"]
    plain = agents.admit("wall1", _sample(0), J)
    assert plain.learner.config.motor == "position"


def test_a_publisher_declares_its_change_channels():
    """The first message's change_channels set the new agent's learner (with its motor
    kind); other channels later are counted malformed with a reason; unsaid is fine."""
    agents = Agents(lambda a: Learner(**SMALL))

    def msg(seq, **said):
        return json.dumps({"seq": seq, "t": 0.0, "motor": [0.1], "sensor": [1.0, 2.0, 3.0],
                           **said}).encode()

    proc = agents.admit("pend1", msg(0, motor_kind="command", change_channels=[2]), J)
    assert proc.learner.config.change_channels == (2,)
    assert proc.learner.config.motor == "command"
    assert proc.process(msg(0, change_channels=[2]), J).batch is not None
    assert proc.process(msg(1), J).batch is not None  # unsaid: fine
    res = proc.process(msg(2, change_channels=[0]), J)
    assert res.batch is None and proc.counters.malformed == 1
    assert "change_channels [0]" in res.events[0]["reason"]
    assert agents.admit("wall1", _sample(0), J).learner.config.change_channels == ()
