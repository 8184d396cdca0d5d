"""Service fault handling: malformed input mixed into a valid stream, SIGTERM mid-run
followed by ``--resume`` (estimates identical to an uninterrupted run), a full queue, and
SIGINT with the recording sinks."""

from __future__ import annotations

import json
import signal
import time

import numpy as np
import zenoh

from hsmc import wire
from hsmc.sim import WallWorld, preset
from hsmc.types import SampleBatch


def _bad_messages() -> list[tuple[bytes, str, str]]:
    """(payload, encoding, expected reason fragment) -- one of each kind of bad input."""
    pb = wire.SAMPLES_PROTOBUF
    two_dim = SampleBatch(np.arange(2), np.zeros(2), np.zeros((2, 2)), np.ones((2, 1)))
    short = wire.proto.encode_fields(
        "SampleBatch",
        {
            "seq": [1, 2],
            "t": [0, 0],
            "motor_dim": 1,
            "motor": [0.1, 0.2],
            "sensor_dim": 1,
            "sensor": [1.0],
        },
    )
    valid = wire.encode_samples(two_dim, pb)
    return [
        (b"{not json", wire.JSON_ENCODING, "bad JSON"),
        (b'{"seq": 1, "t": 0, "motor": [NaN], "sensor": [1]}', wire.JSON_ENCODING, "non-finite"),
        (b'{"seq": 1, "t": 0, "motor": [0.1]}', wire.JSON_ENCODING, "missing field"),
        (valid, "application/protobuf;hsmc.TruthBatch", "wrong schema"),
        (valid, pb, "dimension change"),
        (short, pb, "1 values for 2x1"),
        (valid[:-3], pb, "truncated"),
        (b"\x89PNG", "image/png", "unsupported encoding"),
        (b"{" + b" " * (wire.MAX_PAYLOAD_BYTES + 1) + b"}", wire.JSON_ENCODING, "oversize"),
    ]


def test_malformed_input_is_counted_and_valid_samples_all_learned(
        endpoint, zsession, procs, start_learn, collect, wait_alive, estimates_by_seq,
        offline_by_seq) -> None:
    steps, batch, seed = 1500, 50, 4
    c = WallWorld(preset("translate5"), seed=seed).step(steps)
    bad = _bad_messages()
    block = zenoh.CongestionControl.BLOCK
    learner = start_learn(endpoint, "--max-samples", str(steps))
    with (
        zsession(endpoint) as s,
        s.declare_subscriber("hsmc/m1/estimates") as sub,
        s.declare_subscriber("hsmc/m1/events") as evsub,
    ):
        wait_alive(s, "hsmc/_alive/learner/*")
        pub = s.declare_publisher("hsmc/m1/samples", congestion_control=block)
        for j, i in enumerate(range(0, steps, batch)):
            b = SampleBatch(c.seq[i:i + batch], c.t[i:i + batch], c.motor[i:i + batch],
                            c.sensor[i:i + batch])
            pub.put(wire.encode_samples(b, wire.SAMPLES_PROTOBUF), encoding=wire.SAMPLES_PROTOBUF)
            if j < len(bad):
                pub.put(bad[j][0], encoding=bad[j][1])
        pub.undeclare()
        msgs = collect(sub, lambda m: len(m) >= steps // batch, timeout=60)
        events = [json.loads(p) for _, p, _ in collect(evsub, lambda m: False, timeout=0.5)]
    rep = procs.report(learner, 60)
    got = estimates_by_seq(msgs)
    assert sorted(got) == list(range(steps))  # no valid sample lost
    assert got == offline_by_seq("translate5", seed, steps, batch)  # none perturbed
    stream = rep["agents"]["m1"]["stream"]
    assert stream["malformed"] == len(bad)
    assert stream["samples"] == steps and stream["gaps"] == 0
    reasons = [e["reason"] for e in events if e["kind"] == "malformed"]
    assert len(reasons) == len(bad)
    for (_, _, why), reason in zip(bad, reasons, strict=True):
        assert why in reason, (why, reason)


def test_sigterm_checkpoint_and_resume_equal_uninterrupted(
        tmp_path, endpoint, zsession, procs, start_sim, start_learn, collect, wait_alive,
        estimates_by_seq, offline_by_seq) -> None:
    steps, batch, seed = 6000, 100, 5
    ckpt = tmp_path / "ckpt"
    sim = dict(batch=batch, seed=seed)
    learner = start_learn(endpoint, "--checkpoint", str(ckpt), "--checkpoint-every", "1")
    with zsession(endpoint) as s, s.declare_subscriber("hsmc/r1/estimates") as sub:
        wait_alive(s, "hsmc/_alive/learner/*")
        sim1 = start_sim(endpoint, "r1", steps, "--rate", "2000", **sim)
        first = collect(sub, lambda m: len(m) >= 25, timeout=60, settle=0)
        learner.send_signal(signal.SIGTERM)
        t0 = time.monotonic()
        rc, out, err = procs.finish(learner, timeout=5.0)  # raises if it takes longer
        exit_s = time.monotonic() - t0
        first += collect(sub, lambda m: False, timeout=0.3)
    sim1.kill()
    assert rc == 0, err[-2000:]
    index = json.loads((ckpt / "service.json").read_text())
    k = json.loads(out.strip().splitlines()[-1])["agents"]["r1"]["stream"]["samples"]
    assert index["agents"]["r1"]["last_seq"] == k - 1
    assert sorted(estimates_by_seq(first)) == list(range(k))
    assert 0 < k < steps

    learner2 = start_learn(endpoint, "--checkpoint", str(ckpt), "--resume", "--max-samples",
                           str(steps))
    with zsession(endpoint) as s, s.declare_subscriber("hsmc/r1/estimates") as sub:
        wait_alive(s, "hsmc/_alive/learner/*")
        sim2 = start_sim(endpoint, "r1", steps, **sim)
        second = collect(sub, lambda m: len(m) >= (steps - k) // batch, timeout=60)
    rep = procs.report(learner2, 60)
    procs.report(sim2, 30)
    got = estimates_by_seq(second)
    assert sorted(got) == list(range(k, steps))
    assert rep["agents"]["r1"]["stream"]["skipped"] == k
    ref = offline_by_seq("translate5", seed, steps, batch)
    assert {s: ref[s] for s in range(k, steps)} == got
    print(f"SIGTERM exit took {exit_s:.2f} s; checkpoint at {k} samples")


def test_full_queue_drops_are_counted_never_silent(endpoint, zsession, procs, start_learn,
                                                   collect, wait_alive) -> None:
    """With a one-message queue and no back-pressure, a burst overflows: every message is
    either learned or counted (and reported on events) as dropped."""
    n = 1500
    block = zenoh.CongestionControl.BLOCK
    learner = start_learn(endpoint, "--queue", "1", "--queue-block", "0", "--idle-exit", "2")
    with zsession(endpoint) as s, s.declare_subscriber("hsmc/d1/events") as evsub:
        wait_alive(s, "hsmc/_alive/learner/*")
        for i in range(n):
            msg = {"seq": i, "t": i * 0.01, "motor": [0.001 * i], "sensor": [2.0]}
            s.put("hsmc/d1/samples", json.dumps(msg), encoding=wire.JSON_ENCODING,
                  congestion_control=block)
        rep = procs.report(learner, 60)
        events = [json.loads(p) for _, p, _ in collect(evsub, lambda m: False, timeout=0.5)]
    stream = rep["agents"]["d1"]["stream"]
    assert stream["dropped"] > 0
    assert stream["samples"] + stream["dropped"] == n
    assert sum(e["messages"] for e in events if e["kind"] == "dropped") == stream["dropped"]
    assert stream["gaps"] > 0 and stream["missing"] <= stream["dropped"]


def test_sigint_with_recording_sinks_exits_cleanly(tmp_path, endpoint, zsession, procs,
                                                   start_sim, start_learn, collect,
                                                   wait_alive) -> None:
    """SIGINT reaches the service even with the rerun sink (whose SDK installs its own
    native handler): a clean exit within 5 s, recordings closed."""
    rrd, mcap = tmp_path / "x.rrd", tmp_path / "x.mcap"
    learner = start_learn(endpoint, "--rrd", str(rrd), "--mcap", str(mcap))
    with zsession(endpoint) as s, s.declare_subscriber("hsmc/i1/estimates") as sub:
        wait_alive(s, "hsmc/_alive/learner/*")
        start_sim(endpoint, "i1", 20000, "--rate", "2000", batch=50)
        collect(sub, lambda m: len(m) >= 20, timeout=60, settle=0)
        learner.send_signal(signal.SIGINT)
        rc, out, err = procs.finish(learner, timeout=5.0)
    assert rc == 0, err[-2000:]
    n = json.loads(out.strip().splitlines()[-1])["agents"]["i1"]["stream"]["samples"]
    assert 1000 <= n < 20000
    assert rrd.stat().st_size > 0 and mcap.stat().st_size > 0
