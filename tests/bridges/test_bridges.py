"""Bridges (issue 4 §3): ``hsmc record`` / ``hsmc replay`` over a local zenoh session.

Peers on tcp/127.0.0.1 with fixed per-test ports and multicast scouting off; the recorder
listens, the replayer connects and waits for the recorder's subscription before publishing.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = ROOT / "recordings" / "fixtures" / "translate-rotate-3x2.mcap"
ENV = {**os.environ, "RERUN_ANALYTICS": "0"}
ZARGS = ["-m", "peer", "--no-multicast-scouting"]


def messages(path: Path) -> list[tuple[str, bytes, str]]:
    from hsmc.mcap.reader import iter_mcap

    return [(k, p, e) for k, p, e, _ in iter_mcap(str(path))]


def record_replay(src: Path, out: Path, port: int, n: int, *replay_args: str) -> str:
    """Record ``n`` messages on a listening peer while ``src`` is replayed into it."""
    rec = subprocess.Popen(
        [sys.executable, "-m", "hsmc", "record", "-k", "hsmc/**", "-o", str(out),
         "--max-messages", str(n), "--max-duration", "60", *ZARGS,
         "-l", f"tcp/127.0.0.1:{port}"],
        cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        rep = subprocess.run(
            [sys.executable, "-m", "hsmc", "replay", str(src), "--wait", "20", *replay_args,
             *ZARGS, "-e", f"tcp/127.0.0.1:{port}"],
            cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=60,
        )
        assert rep.returncode == 0, rep.stderr
        _, err = rec.communicate(timeout=60)
    finally:
        if rec.poll() is None:
            rec.kill()
            rec.wait(timeout=10)
    assert rec.returncode == 0, err
    return rep.stderr


def test_record_replay_record_round_trip(tmp_path: Path) -> None:
    original = messages(FIXTURE)
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    log = record_replay(FIXTURE, a, 27431, len(original), "--max-rate")
    assert f"replayed {len(original)} messages" in log
    first = messages(a)
    assert first == original  # payloads, keys, encodings and order
    record_replay(a, b, 27432, len(first), "--rate", "50")
    assert messages(b) == first


def test_replay_topics_remap_and_offset(tmp_path: Path) -> None:
    original = messages(FIXTURE)
    samples = [(k, p, e) for k, p, e in original if k.endswith("/samples")]
    out = tmp_path / "c.mcap"
    # the fixture's messages are one per second of sim time: skip the first 100 s
    kept = samples[99:]
    record_replay(FIXTURE, out, 27433, len(kept), "--max-rate", "--topics", "/hsmc/sim/samples",
                  "--remap", "hsmc/sim:=hsmc/robot7", "--start-offset", "98.5")
    got = messages(out)
    assert [p for _, p, _ in got] == [p for _, p, _ in kept]
    assert {k for k, _, _ in got} == {"hsmc/robot7/samples"}
    assert {e for _, _, e in got} == {samples[0][2]}


@pytest.mark.parametrize("bad", ["OLD", ":=new"])
def test_replay_rejects_bad_remap(bad: str) -> None:
    res = subprocess.run(
        [sys.executable, "-m", "hsmc", "replay", str(FIXTURE), "--remap", bad, *ZARGS],
        cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=30,
    )
    assert res.returncode == 2 and "Traceback" not in res.stderr and "--remap" in res.stderr


def test_record_stops_after_max_duration_with_a_valid_file(tmp_path: Path) -> None:
    out = tmp_path / "empty.mcap"
    res = subprocess.run(
        [sys.executable, "-m", "hsmc", "record", "-k", "hsmc/nobody/**", "-o", str(out),
         "--max-duration", "0.5", *ZARGS, "-l", "tcp/127.0.0.1:27434"],
        cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=30,
    )
    assert res.returncode == 0, res.stderr
    assert "recorded 0 messages" in res.stderr
    from hsmc.mcap.info import info

    d = info(str(out))
    assert d["messages"] == 0 and d["metadata"]["hsmc.record"]["keys"] == '["hsmc/nobody/**"]'


@pytest.mark.skipif(not (ROOT / "hsmc" / "service" / "learn_cmd.py").exists(),
                    reason="hsmc learn (service issue) not available")
def test_replay_into_live_learner_equals_offline_learning(tmp_path: Path) -> None:
    src = ROOT / "recordings" / "fixtures" / "translate5.mcap"
    live, offline = tmp_path / "live.mcap", tmp_path / "offline.mcap"
    learner = subprocess.Popen(
        [sys.executable, "-m", "hsmc", "learn", "--agent", "sim", "--max-samples", "5000",
         "--mcap", str(live), *ZARGS, "-l", "tcp/127.0.0.1:27435"],
        cwd=ROOT, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    try:
        rep = subprocess.run(
            [sys.executable, "-m", "hsmc", "replay", str(src), "--max-rate", "--wait", "20",
             "--topics", "/hsmc/sim/samples", "-q", *ZARGS, "-e", "tcp/127.0.0.1:27435"],
            cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=60,
        )
        assert rep.returncode == 0, rep.stderr
        _, err = learner.communicate(timeout=60)
    finally:
        if learner.poll() is None:
            learner.kill()
            learner.wait(timeout=10)
    assert learner.returncode == 0, err
    res = subprocess.run(
        [sys.executable, "-m", "hsmc", "learn", "--input", str(src), "--max-samples", "5000",
         "--mcap", str(offline)],
        cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=60,
    )
    assert res.returncode == 0, res.stderr

    def estimates(p: Path) -> list[bytes]:
        return [m for k, m, _ in messages(p) if k == "hsmc/sim/estimates"]

    off, got = estimates(offline), estimates(live)
    assert len(off) == 50 and len(got) >= 50  # the live learner may drain its queue first
    assert got[:50] == off  # byte-identical estimates live and offline


def test_replay_loop_repeats_until_interrupted(tmp_path: Path) -> None:
    import signal

    original = messages(FIXTURE)
    out = tmp_path / "loop.mcap"
    rec = subprocess.Popen(
        [sys.executable, "-m", "hsmc", "record", "-o", str(out), "--max-messages",
         str(2 * len(original)), "--max-duration", "60", *ZARGS, "-l", "tcp/127.0.0.1:27436"],
        cwd=ROOT, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    rep = subprocess.Popen(
        [sys.executable, "-m", "hsmc", "replay", str(FIXTURE), "--loop", "--rate", "200",
         "--wait", "20", "-q", *ZARGS, "-e", "tcp/127.0.0.1:27436"],
        cwd=ROOT, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    try:
        _, rec_err = rec.communicate(timeout=60)
        assert rec.returncode == 0, rec_err
        assert rep.poll() is None  # still looping
        rep.send_signal(signal.SIGINT)
        _, rep_err = rep.communicate(timeout=20)
    finally:
        for p in (rec, rep):
            if p.poll() is None:
                p.kill()
                p.wait(timeout=10)
    assert rep.returncode == 0 and "Traceback" not in rep_err
    assert messages(out) == original + original
