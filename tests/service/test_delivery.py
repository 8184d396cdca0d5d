"""Issue 11, defects 1, 6 and 16 over a real zenoh network: the simulator waits for its
subscriber (it really waits now), its end-of-stream marker is acknowledged by the learner
before it exits, every sample of a batch-1 max-rate run is learned, and the truth is
recorded by default with --mcap."""

from __future__ import annotations

import json

import pytest

zenoh = pytest.importorskip("zenoh")
ZFLAGS = ["--no-multicast-scouting"]


def test_sim_started_first_waits_and_nothing_is_lost(tmp_path, procs, endpoint, zsession,
                                                     wait_alive, hsmc) -> None:
    steps = 3000
    out = tmp_path / "run.mcap"
    sim = procs.start("sim", "-l", endpoint, *ZFLAGS, "--steps", str(steps), "--batch", "1",
                      "--max-rate", "--wait-subscriber", "120", "--linger", "60")
    wait_alive(zsession(endpoint), "hsmc/robot1/alive/sim", timeout=60)
    # the simulator is up and (correctly) waiting for a subscriber: start the learner
    learner = procs.start("learn", "-e", endpoint, *ZFLAGS, "--mcap", str(out),
                          "--idle-exit", "3", "--queue-block", "30")
    rep_sim = procs.report(sim, 180)
    rep = procs.report(learner, 180)
    assert rep_sim["published"] == steps
    assert rep_sim["acknowledged"] is True
    stream = rep["agents"]["robot1"]["stream"]
    assert stream["samples"] == steps, stream
    assert stream["missing"] == 0 and stream["unlearned"] == 0
    res = hsmc("score", str(out), "--json", timeout=120)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["agents"]["robot1"]["samples"] > 0
