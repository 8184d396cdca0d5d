"""Live and offline learning run the same processing step: ``hsmc learn --input`` on the
MCAP a live learner recorded gives byte-identical estimates; a damaged file gives a
one-line error and a non-zero exit."""

from __future__ import annotations

import pytest

from .support import (
    ZFLAGS,
    endpoint,
    finish,
    free_port,
    hsmc,
    processes,
    report,
    wait_alive,
    zsession,
)

pytest.importorskip("zenoh")
pytest.importorskip("hsmc.sinks.mcap_sink")
from hsmc.mcap.reader import iter_mcap  # noqa: E402


def _estimates(path: str) -> list[tuple[str, bytes, str]]:
    return [(k, p, e) for k, p, e, _ in iter_mcap(path) if k.endswith("/estimates")]


def test_offline_replay_of_live_recording_is_identical(tmp_path) -> None:
    steps = 3000
    live, off = str(tmp_path / "live.mcap"), str(tmp_path / "off.mcap")
    ep = endpoint(free_port())
    with processes() as procs:
        procs.append(
            learner := hsmc(
                "learn",
                "-l",
                ep,
                *ZFLAGS,
                "--max-samples",
                str(steps),
                "--mcap",
                live,
                "--record-truth",
            )
        )
        with zsession(ep) as s:
            wait_alive(s, "hsmc/_alive/learner/*")
            procs.append(
                sim := hsmc(
                    "sim",
                    "-e",
                    ep,
                    *ZFLAGS,
                    "--agent",
                    "o1",
                    "--steps",
                    str(steps),
                    "--batch",
                    "100",
                    "--max-rate",
                    "--seed",
                    "3",
                )
            )
            report(learner, 60)
        report(sim, 30)
    rep = report(hsmc("learn", "--input", live, "--mcap", off), 60)
    assert rep["agents"]["o1"]["stream"]["samples"] == steps
    a, b = _estimates(live), _estimates(off)
    assert len(a) == steps // 100
    assert a == b
    truth = [k for k, *_ in iter_mcap(live) if k.endswith("/truth")]
    assert truth  # --record-truth kept the ground truth next to the estimates


def test_damaged_recording_gives_one_line_error(tmp_path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 100)
    rc, out, err = finish(hsmc("learn", "--input", str(bad)), 30)
    assert rc != 0
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and "bad.mcap" in err
