"""``hsmc sim --world NAME`` publishes the command-driven worlds over zenoh like the wall:
a learner receives every sample (2-D commands, 4 ranges), and wall-only options are
refused in one line."""

from __future__ import annotations

import pytest

pytest.importorskip("zenoh")
ZFLAGS = ["--no-multicast-scouting"]


def test_sim_publishes_the_rooms_world_to_a_learner(procs, endpoint):
    steps = 1500
    learner = procs.start("learn", "-l", endpoint, *ZFLAGS, "--idle-exit", "3")
    sim = procs.start("sim", "--world", "rooms", "-e", endpoint, *ZFLAGS, "--steps",
                      str(steps), "--batch", "50", "--max-rate", "--wait-subscriber", "60",
                      "--linger", "30")
    rep_sim = procs.report(sim, 120)
    rep = procs.report(learner, 120)
    assert rep_sim["published"] == steps and rep_sim["acknowledged"] is True
    stream = rep["agents"]["robot1"]["stream"]
    assert stream["samples"] == steps and stream["missing"] == 0, stream


def test_sim_refuses_wall_options_for_a_command_world(hsmc):
    out = hsmc("sim", "--world", "arm", "--sigma-m", "0.2", "--steps", "5")
    assert out.returncode == 2
    assert "wall-world options" in out.stderr and "Traceback" not in out.stderr
