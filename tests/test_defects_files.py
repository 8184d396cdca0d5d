"""Issue 11, the command line and the files: resume from nothing, tampered checkpoints,
recorded times and truth, hostile truth in a recording, damaged chunks, error messages."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hsmc import wire
from hsmc.service.loopback import endpoint, free_port

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT / "recordings" / "fixtures" / "translate5.mcap"
ENV = {**os.environ, "RERUN_ANALYTICS": "0", "PYTHONPATH": str(ROOT)}
Z = ["--no-multicast-scouting", "-m", "peer"]


def hsmc(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "hsmc", *args], cwd=ROOT, env=ENV,
                          capture_output=True, text=True, timeout=timeout)


def one_line_error(res: subprocess.CompletedProcess[str], rc: int, *words: str) -> str:
    assert res.returncode == rc, (res.returncode, res.stderr[-2000:])
    assert "Traceback" not in res.stderr
    last = res.stderr.strip().splitlines()[-1]
    for w in words:
        assert w in last, last
    return last


# -- defect 4 ------------------------------------------------------------------------------
def test_resume_from_a_missing_checkpoint_is_an_error(tmp_path):
    typo = tmp_path / "chekpoint"
    ep = endpoint(free_port())
    res = hsmc("learn", "--resume", "--checkpoint", str(typo), "-l", ep, *Z,
               "--max-duration", "0.2")
    one_line_error(res, 2, str(typo), "--resume-if-present")
    res = hsmc("learn", "--resume-if-present", "--checkpoint", str(typo), "-l", ep, *Z,
               "--max-duration", "0.2")
    assert res.returncode == 0, res.stderr


# -- defect 14, from the command line ------------------------------------------------------
def _checkpoint(tmp_path: Path) -> Path:
    from hsmc.core.learner import Learner
    from hsmc.service.checkpoint import save_checkpoint
    from hsmc.service.processor import AgentProcessor
    from hsmc.sim.wall import WallWorld, preset
    from hsmc.types import SampleBatch

    c = WallWorld(preset("translate5"), seed=0).step(2500)
    proc = AgentProcessor("robot1", Learner(n_prototypes=24, warmup=200, first_recluster=400,
                                            recluster_every=600, apply_delay=100, k_max=6))
    for i in range(0, 2500, 100):
        sl = slice(i, i + 100)
        proc.process(wire.encode_samples(SampleBatch(c.seq[sl], c.t[sl], c.motor[sl],
                                                     c.sensor[sl])), wire.SAMPLES_PROTOBUF)
    d = tmp_path / "ckpt"
    save_checkpoint(d, {"robot1": proc})
    return d


@pytest.mark.parametrize("damage", ["alpha", "interval", "truncated", "last_seq", "index"])
def test_tampered_checkpoint_is_one_line_and_exit_2(tmp_path, damage):
    from hsmc import persist

    d = _checkpoint(tmp_path)
    snap = d / "robot1.npz"
    if damage in ("alpha", "interval"):
        st = persist.loads(snap.read_bytes())
        if damage == "alpha":
            assert st["meta"]["partition"] is not None
            st["alpha"] = st["alpha"][:-1]
        else:
            st["meta"]["interval"] = 0
        persist.save(snap, st)
    elif damage == "truncated":
        snap.write_bytes(snap.read_bytes()[:1000])
    else:
        index = json.loads((d / "service.json").read_text())
        if damage == "last_seq":
            index["agents"]["robot1"]["last_seq"] = 2**63 - 1
        else:
            index["agents"]["robot1"] = {"learner": "robot1.npz", "dims": "x"}
        (d / "service.json").write_text(json.dumps(index))
    res = hsmc("learn", "--resume", "--checkpoint", str(d), "-l", endpoint(free_port()), *Z,
               "--max-duration", "0.2")
    one_line_error(res, 2, "robot1")


# -- defects 3, 6, 12 ------------------------------------------------------------------
def test_offline_recording_keeps_the_input_times(tmp_path):
    from hsmc.mcap.info import info

    out = tmp_path / "out.mcap"
    res = hsmc("learn", "--input", str(FIXTURE), "--mcap", str(out))
    assert res.returncode == 0, res.stderr
    src, got = info(str(FIXTURE)), info(str(out))
    assert got["start_ns"] == src["start_ns"] and got["end_ns"] == src["end_ns"]


def test_score_without_truth_is_an_error_and_min_ari_says_fail(tmp_path):
    from hsmc.mcap.reader import iter_mcap
    from hsmc.mcap.writer import McapWriter

    out = tmp_path / "out.mcap"
    assert hsmc("learn", "--input", str(FIXTURE), "--mcap", str(out)).returncode == 0
    res = hsmc("score", str(out), "--min-ari", "1.5")  # above any ARI
    one_line_error(res, 3, "FAIL", "1.5")
    bare = tmp_path / "bare.mcap"
    w = McapWriter(str(bare))
    for key, payload, enc, t in iter_mcap(str(out)):
        if not key.endswith("/truth"):
            w.write(key, payload, enc, t)
    w.finish()
    one_line_error(hsmc("score", str(bare)), 1, "no truth")


def test_hostile_truth_in_a_recording_is_counted_not_a_traceback(tmp_path):
    from hsmc.mcap.reader import iter_mcap
    from hsmc.mcap.writer import McapWriter

    learned = tmp_path / "learned.mcap"
    assert hsmc("learn", "--input", str(FIXTURE), "--mcap", str(learned)).returncode == 0
    deep = b'{"seq": 1, "config": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"
    path = tmp_path / "hostile.mcap"
    w = McapWriter(str(path))
    for i, (key, payload, enc, t) in enumerate(iter_mcap(str(learned))):
        w.write(key, payload, enc, t)
        if i % 20 == 0:
            w.write("hsmc/sim/truth", deep, wire.JSON_ENCODING, t)
    w.finish()
    res = hsmc("learn", "--input", str(path))
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr[-2000:]
    rep = json.loads(res.stdout)
    bad = rep["agents"]["sim"]["stream"]["truth_malformed"] + sum(
        rep.get("truth_malformed_without_agent", {}).values())
    assert bad > 0
    res = hsmc("score", str(path), "--json")
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr[-2000:]
    assert json.loads(res.stdout)["undecodable"] > 0


# -- defect 20 -------------------------------------------------------------------------
def test_recover_keeps_every_intact_chunk_and_info_checks_crcs(tmp_path):
    from hsmc.mcap.info import info
    from hsmc.mcap.reader import iter_mcap
    from hsmc.mcap.synth import write_sim_recording

    src = tmp_path / "src.mcap"
    write_sim_recording(str(src), "translate5", steps=60_000, batch=100)
    data = src.read_bytes()
    chunks = []
    pos = 8
    while pos + 9 <= len(data) and data[pos] != 0x0F:  # up to the data end
        length = int.from_bytes(data[pos + 1:pos + 9], "little")
        if data[pos] == 0x06:
            chunks.append(pos)
        pos += 9 + length
    assert len(chunks) >= 3, len(chunks)
    bad = bytearray(data)
    bad[chunks[0] + 200] ^= 0xFF  # one flipped byte in the first chunk
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(bytes(bad))
    one_line_error(hsmc("mcap", "info", str(broken)), 1, "damaged", "recover")
    out = tmp_path / "rec.mcap"
    res = hsmc("mcap", "recover", str(broken), str(out))
    assert res.returncode == 0, res.stderr
    n_full = info(str(src))["messages"]
    got = list(iter_mcap(str(out)))
    assert n_full // 2 < len(got) < n_full
    assert hsmc("mcap", "info", str(out)).returncode == 0


# -- defects 9 and 10 ------------------------------------------------------------------
def test_errors_say_what_to_do(tmp_path):
    one_line_error(hsmc("learn", "--input", str(FIXTURE), "--set", "n_prototypes=abc"), 2,
                   "n_prototypes", "int")
    one_line_error(hsmc("sim", "-e", "tcp/127.0.0.1", *Z[:1], "--steps", "1"), 2,
                   "port", "tcp/127.0.0.1:7447")
    one_line_error(hsmc("mcap", "recover", "nope.mcap", str(tmp_path / "x.mcap")), 1,
                   "nope.mcap", "no such file")
    res = hsmc("--version")
    assert res.returncode == 0 and res.stdout.startswith("hsmc ")
    for cmd in ("score", "mcap", "learn", "sim"):
        assert hsmc(cmd, "--help").returncode == 0


def test_eval_into_a_closed_pipe_is_not_a_traceback():
    p = subprocess.Popen([sys.executable, "-m", "hsmc", "eval", "--steps", "1500",
                          "--seeds", "0-1", "--json"] if False else
                         [sys.executable, "-m", "hsmc", "eval", "--steps", "1500",
                          "--seeds", "0-1"],
                         cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()  # like `| head` that has already left
    _, err = p.communicate(timeout=300)
    assert b"Traceback" not in err, err[-2000:]
    assert b"BrokenPipe" not in err
    assert np.isfinite(p.returncode)


def test_replay_that_would_publish_nothing_is_an_error():
    """Defect 9: --remap matching nothing, --start-offset past the end."""
    import importlib

    sys.path.insert(0, str(ROOT))  # this tree's bridges (hsmc.bridges may be installed elsewhere)
    try:
        mod = importlib.import_module("bridges.replay")
    finally:
        sys.path.remove(str(ROOT))
    with pytest.raises(ValueError, match="matches no key"):
        mod.check_plan(str(FIXTURE), None, mod.parse_remap(["hsmc/nobody:=hsmc/x"]), 0.0)
    with pytest.raises(ValueError, match="past the end"):
        mod.check_plan(str(FIXTURE), None, [], 1e6)
    mod.check_plan(str(FIXTURE), None, mod.parse_remap(["hsmc/sim:=hsmc/r2"]), 1.0)


def test_json_channels_have_a_jsonschema_and_events_travel_as_json(tmp_path):
    """Defect 7: no schemaless JSON channel; learn --mcap records events as hsmc record
    does (JSON, as published on zenoh)."""
    from mcap.reader import make_reader

    out = tmp_path / "out.mcap"
    assert hsmc("learn", "--input", str(FIXTURE), "--mcap", str(out)).returncode == 0
    with open(out, "rb") as f:
        s = make_reader(f).get_summary()
    chans = {c.topic: c for c in s.channels.values()}
    ev = chans["/hsmc/sim/events"]
    assert ev.message_encoding == "json"
    assert s.schemas[ev.schema_id].encoding == "jsonschema"
    assert s.schemas[ev.schema_id].name == "hsmc.Event"
    json.loads(s.schemas[ev.schema_id].data)
    for c in chans.values():
        if c.message_encoding == "json":
            assert c.schema_id != 0, c.topic
