"""``hsmc eval`` on the command-driven worlds: the label-trained ceiling on short runs
(margins below what these seeds measure), the Gaussian HMM baseline, and the options."""

import subprocess
import sys

import numpy as np
import pytest

from hsmc.evaluation.ceiling import ceiling_ari, joint_states
from hsmc.evaluation.evaluate import RunSpec, evaluate_run, parse_baselines
from hsmc.sim import make_world


def _ceilings(name, seeds=(0, 1, 2), steps=20000):
    if name == "pendulum":
        pytest.importorskip("gymnasium")
    out = []
    for s in seeds:
        c = make_world(name, s).step(steps)
        out.append(ceiling_ari(np.hstack([c.motor, c.sensor]), c.config, steps // 2, seed=s))
    return out


# measured on 20 000 steps, seeds 0-2 (40 000 steps, seeds 0-4: docs/worlds.md)
@pytest.mark.parametrize(("name", "floor", "measured"), [
    ("arm", 0.30, "0.262 0.570 0.367"),
    ("rooms", 0.85, "0.879 0.948 0.941"),
    ("pendulum", 0.60, "0.515 0.785 0.759"),
    ("translate5", 0.99, "0.999 0.999 0.999"),
])
def test_label_trained_ceiling_on_a_short_run(name, floor, measured):
    vals = _ceilings(name)
    assert np.median(vals) >= floor, (vals, measured)
    assert max(vals) < 0.9995 or name == "translate5"  # the new worlds are not trivial


def test_ceiling_needs_both_labels_and_dynamics():
    c = make_world("rooms", 0).step(12000)
    x = np.hstack([c.motor, c.sensor])
    shuffled = np.random.default_rng(0).permutation(c.config)  # labels with no dynamics
    assert ceiling_ari(x, shuffled, 6000) < 0.05
    states, cent = joint_states(x, 6000, 150)
    assert states.shape == (12000,) and cent.shape == (150, 6)
    with pytest.raises(ValueError, match="half"):
        joint_states(x, 100, 150)


def test_hmm_baseline_with_k_and_3k_states():
    pytest.importorskip("hmmlearn")
    from hsmc.evaluation.hmm import hmm_ari

    c = make_world("rooms", 0).step(8000)
    x = np.hstack([c.motor, c.sensor])
    # measured 0.000 with 3 states (it models the commands), 0.769 with 9 (rooms x regions)
    assert abs(hmm_ari(x, c.config, 4000, 3)[0]) < 0.2
    ari_9, cov = hmm_ari(x, c.config, 4000, 9)
    assert ari_9 > 0.6 and cov == "full"
    with pytest.raises(ValueError, match="k >= 1"):
        hmm_ari(x, c.config, 4000, 0)


def test_eval_runs_a_command_world_and_tells_the_learner():
    r = evaluate_run(RunSpec("rooms", seed=0, steps=6000, baseline=False))
    assert r["motor"] == "command" and r["steps"] == 6000
    assert r["ceiling_ari_top"] > 0.5
    assert r["paper_ari_state"] is None and r["hmm_ari"] is None
    assert r["filter_oracle_bits_per_step"] is not None
    wall = evaluate_run(RunSpec("translate5", seed=0, steps=4000, baseline=False,
                                motor="command"))
    assert wall["motor"] == "command"


def test_parse_baselines():
    assert parse_baselines("paper,hmm") == {"paper", "hmm"}
    assert parse_baselines("none") == set()
    with pytest.raises(ValueError, match="bad --baseline"):
        parse_baselines("hmmm")


@pytest.mark.parametrize("args", [["--scenario", "arm", "--sigma-m", "0.2"],
                                  ["--scenario", "rooms", "--baseline", "bogus"]])
def test_bad_world_options_are_one_line(args):
    out = subprocess.run([sys.executable, "-m", "hsmc", "eval", "--seeds", "0", *args],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr


def test_hmm_without_hmmlearn_names_the_extra(monkeypatch):
    from hsmc.evaluation.hmm import require_hmmlearn

    monkeypatch.setitem(sys.modules, "hmmlearn", None)  # import hmmlearn -> ImportError
    with pytest.raises(ImportError, match=r"pip install -e '\.\[baselines\]'"):
        require_hmmlearn()
