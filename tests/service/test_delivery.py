"""Issue 11, defects 1, 6 and 16 over a real zenoh network: the simulator waits for its
subscriber (it really waits now), its end-of-stream marker is acknowledged by the learner
before it exits, every sample of a batch-1 max-rate run is learned, and the truth is
recorded by default with --mcap."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from .support import ENV, ZFLAGS, endpoint, free_port, hsmc, processes, report, wait_alive, zsession

zenoh = pytest.importorskip("zenoh")


def test_sim_started_first_waits_and_nothing_is_lost(tmp_path) -> None:
    steps = 3000
    ep = endpoint(free_port())
    out = tmp_path / "run.mcap"
    with processes() as procs:
        procs.append(sim := hsmc("sim", "-l", ep, *ZFLAGS, "--steps", str(steps), "--batch",
                                 "1", "--max-rate", "--wait-subscriber", "120",
                                 "--linger", "60"))
        with zsession(ep) as s:
            wait_alive(s, "hsmc/robot1/alive/sim", timeout=60)
        # the simulator is up and (correctly) waiting for a subscriber: start the learner
        procs.append(learner := hsmc("learn", "-e", ep, *ZFLAGS, "--mcap", str(out),
                                     "--idle-exit", "3", "--queue-block", "30"))
        rep_sim = report(sim, 180)
        rep = report(learner, 180)
    assert rep_sim["published"] == steps
    assert rep_sim["acknowledged"] is True
    stream = rep["agents"]["robot1"]["stream"]
    assert stream["samples"] == steps, stream
    assert stream["missing"] == 0 and stream["unlearned"] == 0
    res = subprocess.run([sys.executable, "-m", "hsmc", "score", str(out), "--json"],
                         capture_output=True, text=True, env=ENV, timeout=120)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["agents"]["robot1"]["samples"] > 0
