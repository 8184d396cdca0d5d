"""MCAP recordings: the sink's channels, schemas and metadata, the reader, ``hsmc mcap
info|recover``, ``hsmc score``, ``hsmc learn --input`` on a bundled recording (and the same
file through rerun's MCAP importer), damaged files, and a SIGKILLed writer."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from hsmc import wire
from hsmc.mcap.info import info
from hsmc.mcap.synth import write_sim_recording

ENV = {**os.environ, "RERUN_ANALYTICS": "0"}


def assert_clean_error(res: subprocess.CompletedProcess[str], name: str) -> None:
    assert res.returncode != 0
    assert "Traceback" not in res.stderr
    last = res.stderr.strip().splitlines()[-1]
    assert name in last and ("corrupt" in last or "truncated" in last or "no such" in last)


# -- MCAP sink / source ------------------------------------------------------------------
def test_fixtures_hold_samples_and_truth_of_three_presets(fixtures) -> None:
    for name in ("translate5", "translate-rotate-3x2", "translate-continuous"):
        d = info(str(fixtures / f"{name}.mcap"))
        chans = {c["topic"]: c for c in d["channels"]}
        assert chans["/hsmc/sim/samples"]["messages"] == 200
        assert chans["/hsmc/sim/truth"]["schema"] == "hsmc.TruthBatch (protobuf)"
        assert d["metadata"]["hsmc.run"]["scenario"] == name
    total = sum(os.path.getsize(p) for p in fixtures.glob("*.mcap"))
    assert total < 3_000_000


def test_mcap_sink_channels_schemas_metadata_events(tmp_path: Path, messages) -> None:
    from mcap.reader import make_reader

    from hsmc.sinks.mcap_sink import McapSink
    from hsmc.types import SampleBatch

    path = tmp_path / "s.mcap"
    sink = McapSink(str(path), metadata={"seed": 7, "scenario": "translate5", "config": {"k": 3}})
    b = SampleBatch(np.arange(3), np.arange(3) * 0.01, np.zeros((3, 1)), np.ones((3, 1)))
    sink.on_samples("a1", b, wire.encode_samples(b, wire.SAMPLES_PROTOBUF), wire.SAMPLES_PROTOBUF)
    sink.on_samples("a1", b, wire.encode_samples(b, wire.JSON_ENCODING), wire.JSON_ENCODING)
    sink.on_event("a1", {"kind": "recluster", "sample": 3})
    sink.close()
    sink.close()  # idempotent
    with open(path, "rb") as f:
        r = make_reader(f)
        s = r.get_summary()
        chans = {(c.topic, c.message_encoding): c for c in s.channels.values()}
        assert {t for t, _ in chans} == {"/hsmc/a1/samples", "/hsmc/a1/events", "/hsmc/a1/log"}
        fox = chans[("/hsmc/a1/log", "protobuf")]
        assert s.schemas[fox.schema_id].name == "foxglove.Log"
        assert fox.metadata["hsmc_derived"] == "true"  # viewer only: never replayed
        pb = chans[("/hsmc/a1/samples", "protobuf")]
        assert s.schemas[pb.schema_id].name == "hsmc.SampleBatch"
        assert s.schemas[pb.schema_id].encoding == "protobuf"
        assert pb.metadata == {"zenoh_key": "hsmc/a1/samples",
                               "zenoh_encoding": wire.SAMPLES_PROTOBUF}
        assert ("/hsmc/a1/samples", "json") in chans
        md = {m.name: m.metadata for m in r.iter_metadata()}
        assert md["hsmc.run"]["seed"] == "7" and md["hsmc.run"]["scenario"] == "translate5"
        assert "hsmc_version" in md["hsmc.run"]
    msgs = messages(path)
    assert [k for k, _, _ in msgs] == ["hsmc/a1/samples"] * 2 + ["hsmc/a1/events"]
    back = wire.decode_samples(msgs[1][1], msgs[1][2])
    assert np.array_equal(back.seq, [0, 1, 2])
    assert wire.decode_event(msgs[2][1], msgs[2][2])["kind"] == "recluster"


def test_recover_truncated_file_keeps_complete_chunks(tmp_path: Path, hsmc, messages) -> None:
    src = tmp_path / "full.mcap"
    write_sim_recording(str(src), "translate5", steps=60_000, batch=100)
    data = src.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    assert_clean_error(hsmc("mcap", "info", str(cut)), str(cut))
    out = tmp_path / "rec.mcap"
    res = hsmc("mcap", "recover", str(cut), str(out))
    assert res.returncode == 0, res.stderr
    full, got = messages(src), messages(out)
    assert 0 < len(got) < len(full)
    assert got == full[: len(got)]  # a prefix, nothing reordered or altered
    res = hsmc("mcap", "info", str(out))
    assert res.returncode == 0 and "/hsmc/sim/samples" in res.stdout


def test_damaged_files_give_one_line_errors(tmp_path: Path, fixtures, hsmc) -> None:
    src = fixtures / "translate5.mcap"
    data = src.read_bytes()
    trunc = tmp_path / "trunc.mcap"
    trunc.write_bytes(data[: len(data) // 2])
    corrupt = tmp_path / "corrupt.mcap"
    mid = bytearray(data)
    mid[2000:6000] = os.urandom(4000)  # inside the first chunk, summary intact
    corrupt.write_bytes(bytes(mid))
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(os.urandom(5000))
    for bad in (garbage, tmp_path / "missing.mcap"):
        assert_clean_error(hsmc("score", str(bad)), str(bad))
    for bad in (trunc, corrupt):
        assert_clean_error(hsmc("score", str(bad)), str(bad))
        assert_clean_error(
            hsmc("replay", str(bad), "--max-rate", "--wait", "0", "-q", "-m", "peer",
                 "--no-multicast-scouting", "-l", "tcp/127.0.0.1:0"),
            str(bad),
        )
        assert_clean_error(hsmc("learn", "--input", str(bad)), str(bad))


# -- learn --input, score, rerun mcap convert ---------------------------------------------
@pytest.fixture(scope="module")
def learned(tmp_path_factory: pytest.TempPathFactory, fixtures, hsmc) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("learn")
    src = fixtures / "translate5.mcap"
    r1 = hsmc("learn", "--input", str(src), "--mcap", str(d / "a.mcap"), "--rrd", str(d / "a.rrd"))
    assert r1.returncode == 0, r1.stderr
    r2 = hsmc("learn", "--input", str(src), "--mcap", str(d / "b.mcap"))
    assert r2.returncode == 0, r2.stderr
    return {"a": d / "a.mcap", "b": d / "b.mcap", "rrd": d / "a.rrd"}


def test_learn_input_is_deterministic_and_scores(learned: dict[str, Path], fixtures, hsmc,
                                                 messages) -> None:
    def est(p: Path) -> list[bytes]:
        return [m for k, m, _ in messages(p) if k.endswith("/estimates")]

    a, b = est(learned["a"]), est(learned["b"])
    assert len(a) == 200 and a == b  # byte-identical estimates
    samples = [m for k, m, _ in messages(learned["a"]) if k.endswith("/samples")]
    fixture = [m for k, m, _ in messages(fixtures / "translate5.mcap") if k.endswith("/samples")]
    assert samples == fixture
    res = hsmc("score", str(learned["a"]), "--json")
    assert res.returncode == 0, res.stderr
    r = json.loads(res.stdout)["agents"]["sim"]
    assert r["samples"] == 10_000
    assert max(a for a in r["ari"] if a is not None) >= 0.5


def test_learn_rrd_verifies(learned: dict[str, Path], rerun_bin) -> None:
    rrd = learned["rrd"]
    res = subprocess.run([rerun_bin, "rrd", "verify", str(rrd), str(rrd.with_suffix(".rbl"))],
                         env=ENV, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr


def test_rerun_mcap_convert_decodes_fields(learned: dict[str, Path], tmp_path: Path,
                                           rerun_bin) -> None:
    out = tmp_path / "conv.rrd"
    res = subprocess.run([rerun_bin, "mcap", "convert", str(learned["a"]), "-o", str(out)],
                         env=ENV, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    res = subprocess.run([rerun_bin, "rrd", "print", "-vv", str(out)], env=ENV,
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    text = res.stdout
    assert 'hsmc.SampleBatch:message' in text and 'Struct("seq"' in text
    assert '"motor"' in text and '"sensor"' in text
    assert 'hsmc.EstimateBatch:message' in text and '"posterior"' in text
    assert '"surprise"' in text
    assert "entity_path: /hsmc/sim/log" in text and "TextLog:text" in text  # foxglove.Log


# -- SIGKILL mid-run ----------------------------------------------------------------------
def test_sigkill_loses_at_most_the_last_second(tmp_path: Path, procs, hsmc) -> None:
    from hsmc.mcap.reader import iter_mcap

    src = tmp_path / "long.mcap"
    write_sim_recording(str(src), "translate5", steps=250_000, batch=100)
    out = tmp_path / "killed.mcap"
    proc = procs.start("learn", "--input", str(src), "--mcap", str(out))
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and (not out.exists() or out.stat().st_size < 150_000):
        time.sleep(0.05)  # the first chunks are on disk, past the start-up
    time.sleep(1.5)
    assert proc.poll() is None, "the learner finished before it could be killed"
    killed_at = time.time_ns()
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    rec = tmp_path / "recovered.mcap"
    res = hsmc("mcap", "recover", str(out), str(rec))
    assert res.returncode == 0, res.stderr

    seqs, last_log = [], 0
    for key, payload, enc, log_ns in iter_mcap(str(rec)):
        if key.endswith("/samples"):
            seqs.append(wire.decode_samples(payload, enc).seq)
            last_log = max(last_log, log_ns)
    seq = np.concatenate(seqs)
    assert len(seq) >= 1000 and np.array_equal(seq, np.arange(len(seq)))  # no holes
    # flushed about every second: what is lost was written in the last second (+ slack);
    # the messages keep the input's log times (issue 11, defect 3), so the file's own
    # modification time tells when the last chunk reached the disk
    assert killed_at - out.stat().st_mtime_ns < 1.5e9
    assert last_log > 0

