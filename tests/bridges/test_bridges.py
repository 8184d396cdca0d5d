"""Bridges: ``hsmc record`` / ``hsmc replay`` over a local zenoh session.

Peers on tcp/127.0.0.1 with a free port per test and multicast scouting off; the recorder
listens, the replayer connects and waits for the recorder's subscription before publishing.
"""

from __future__ import annotations

import signal

import pytest

ZARGS = ["-m", "peer", "--no-multicast-scouting"]
FIXTURE = "translate-rotate-3x2.mcap"


@pytest.fixture
def record_replay(procs, hsmc, endpoint):
    """``record_replay(src, out, n, *replay_args)``: record ``n`` messages on a listening
    peer while ``src`` is replayed into it; returns the replay's stderr."""

    def run(src, out, n: int, *replay_args: str) -> str:
        rec = procs.start("record", "-k", "hsmc/**", "-o", str(out), "--max-messages", str(n),
                          "--max-duration", "60", *ZARGS, "-l", endpoint)
        rep = replay(hsmc, endpoint, src, "--wait", "20", *replay_args)
        assert rep.returncode == 0, rep.stderr
        rc, _, err = procs.finish(rec, 60)
        assert rc == 0, err
        return rep.stderr

    return run


def replay(hsmc, endpoint: str, src, *args: str):
    return hsmc("replay", str(src), *args, *ZARGS, "-e", endpoint)


def test_record_replay_record_round_trip(tmp_path, fixtures, messages, record_replay) -> None:
    original = messages(fixtures / FIXTURE)
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    log = record_replay(fixtures / FIXTURE, a, len(original), "--max-rate")
    assert f"replayed {len(original)} messages" in log
    first = messages(a)
    assert first == original  # payloads, keys, encodings and order
    record_replay(a, b, len(first), "--rate", "50")
    assert messages(b) == first


def test_replay_topics_remap_and_offset(tmp_path, fixtures, messages, record_replay) -> None:
    samples = [m for m in messages(fixtures / FIXTURE) if m[0].endswith("/samples")]
    out = tmp_path / "c.mcap"
    # the fixture's messages are one per second of sim time: skip the first 100 s
    kept = samples[99:]
    record_replay(fixtures / FIXTURE, out, len(kept), "--max-rate", "--topics",
                  "/hsmc/sim/samples", "--remap", "hsmc/sim:=hsmc/robot7", "--start-offset",
                  "98.5")
    got = messages(out)
    assert [p for _, p, _ in got] == [p for _, p, _ in kept]
    assert {k for k, _, _ in got} == {"hsmc/robot7/samples"}
    assert {e for _, _, e in got} == {samples[0][2]}


@pytest.mark.parametrize("bad", ["OLD", ":=new"])
def test_replay_rejects_bad_remap(bad: str, fixtures, hsmc) -> None:
    res = hsmc("replay", str(fixtures / FIXTURE), "--remap", bad, *ZARGS, timeout=30)
    assert res.returncode == 2 and "Traceback" not in res.stderr and "--remap" in res.stderr


def test_record_stops_after_max_duration_with_a_valid_file(tmp_path, hsmc, endpoint) -> None:
    from hsmc.mcap.info import info

    out = tmp_path / "empty.mcap"
    res = hsmc("record", "-k", "hsmc/nobody/**", "-o", str(out), "--max-duration", "0.5",
               *ZARGS, "-l", endpoint, timeout=30)
    assert res.returncode == 0, res.stderr
    assert "recorded 0 messages" in res.stderr
    d = info(str(out))
    assert d["messages"] == 0 and d["metadata"]["hsmc.record"]["keys"] == '["hsmc/nobody/**"]'


def test_replay_into_live_learner_equals_offline_learning(tmp_path, fixtures, messages, procs,
                                                          hsmc, endpoint) -> None:
    src = fixtures / "translate5.mcap"
    live, offline = tmp_path / "live.mcap", tmp_path / "offline.mcap"
    learner = procs.start("learn", "--agent", "sim", "--max-samples", "5000", "--mcap",
                          str(live), *ZARGS, "-l", endpoint)
    rep = replay(hsmc, endpoint, src, "--max-rate", "--wait", "20", "--topics",
                 "/hsmc/sim/samples", "-q")
    assert rep.returncode == 0, rep.stderr
    procs.report(learner, 60)
    res = hsmc("learn", "--input", str(src), "--max-samples", "5000", "--mcap", str(offline))
    assert res.returncode == 0, res.stderr

    def estimates(p) -> list[bytes]:
        return [m for k, m, _ in messages(p) if k == "hsmc/sim/estimates"]

    off, got = estimates(offline), estimates(live)
    assert len(off) == 50 and len(got) >= 50  # the live learner may drain its queue first
    assert got[:50] == off  # byte-identical estimates live and offline


def test_replay_loop_repeats_until_interrupted(tmp_path, fixtures, messages, procs,
                                               endpoint) -> None:
    original = messages(fixtures / FIXTURE)
    out = tmp_path / "loop.mcap"
    rec = procs.start("record", "-o", str(out), "--max-messages", str(2 * len(original)),
                      "--max-duration", "60", *ZARGS, "-l", endpoint)
    rep = procs.start("replay", str(fixtures / FIXTURE), "--loop", "--rate", "200", "--wait",
                      "20", "-q", *ZARGS, "-e", endpoint)
    rc, _, rec_err = procs.finish(rec, 60)
    assert rc == 0, rec_err
    assert rep.poll() is None  # still looping
    rep.send_signal(signal.SIGINT)
    rc, _, rep_err = procs.finish(rep, 20)
    assert rc == 0 and "Traceback" not in rep_err
    assert messages(out) == original + original


def test_record_shows_each_topic_once_and_a_periodic_count(capsys):
    from hsmc.bridges.record import _Progress

    p = _Progress(every=0.0)
    p.key("hsmc/a/samples")
    p.key("hsmc/a/samples")
    p.key("hsmc/a/truth")
    p.tick(42)
    err = capsys.readouterr().err
    assert err.count("new topic /hsmc/a/samples") == 1 and "new topic /hsmc/a/truth" in err
    assert "42 messages on 2 topics" in err
