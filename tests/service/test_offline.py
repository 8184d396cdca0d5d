"""Live and offline learning run the same processing step: ``hsmc learn --input`` on the
MCAP a live learner recorded gives byte-identical estimates; a damaged file gives a
one-line error and a non-zero exit."""

from __future__ import annotations


def test_offline_replay_of_live_recording_is_identical(tmp_path, endpoint, zsession, procs,
                                                       start_sim, start_learn, wait_alive,
                                                       messages) -> None:
    steps = 3000
    live, off = str(tmp_path / "live.mcap"), str(tmp_path / "off.mcap")
    learner = start_learn(endpoint, "--max-samples", str(steps), "--mcap", live,
                          "--record-truth")
    with zsession(endpoint) as s:
        wait_alive(s, "hsmc/_alive/learner/*")
        sim = start_sim(endpoint, "o1", steps, seed=3)
        procs.report(learner, 60)
    procs.report(sim, 30)
    rep = procs.report(procs.start("learn", "--input", live, "--mcap", off), 60)
    assert rep["agents"]["o1"]["stream"]["samples"] == steps

    def estimates(path: str) -> list[tuple[str, bytes, str]]:
        return [m for m in messages(path) if m[0].endswith("/estimates")]

    a, b = estimates(live), estimates(off)
    assert len(a) == steps // 100
    assert a == b
    assert any(k.endswith("/truth") for k, _, _ in messages(live))  # --record-truth kept it


def test_damaged_recording_gives_one_line_error(tmp_path, hsmc) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 100)
    res = hsmc("learn", "--input", str(bad), timeout=30)
    assert res.returncode != 0
    assert "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "bad.mcap" in res.stderr
