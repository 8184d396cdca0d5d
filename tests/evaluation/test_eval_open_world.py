"""``hsmc eval`` on scheduled and repeated streams: the open-world fields of its JSON."""

import json
import subprocess
import sys


def _eval(*args):
    out = subprocess.run([sys.executable, "-m", "hsmc", "eval", "--no-baseline", "--json",
                          "--seeds", "0", *args], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)["runs"][0]


def test_eval_feeds_a_stream_several_times_and_scores_the_last_pass():
    run = _eval("--scenario", "translate2", "--steps", "6000", "--passes", "2")
    assert run["passes"] == 2 and run["steps"] == 6000
    assert len(run["ari_curve"]) == 3  # blocks of 2 000 over the last pass
    assert run["ari_top"] >= 0.9  # measured 0.99


def test_eval_takes_a_schedule_and_reports_latency_and_recall():
    run = _eval("--scenario", "translate5", "--phases", "4000:0,1;4000:2,3;4000:0,1")
    assert run["steps"] == 12000
    assert set(run["detection_latency"]) == {"2", "3"}  # the walls of the second phase
    assert set(run["confirmed_latency"]) == {"2", "3"}
    assert run["id_recall"] is not None and 0.0 <= run["id_recall"] <= 1.0
    assert run["ari_last_phase"] is not None
    # two changes, each seen by the detector (4 detections and 5 partitions measured)
    assert run["changes_detected"] >= 2 and run["reclusterings"] >= 4


def test_a_schedule_of_one_phase_is_a_stationary_world():
    """One phase: no change to score (the last-phase metrics raised IndexError)."""
    run = _eval("--scenario", "translate5", "--phases", "4000:0,1,2")
    assert run["steps"] == 4000
    assert run["ari_last_phase"] is None and run["id_recall"] is None
    assert len(run["ari_curve"]) == 2
    assert run["changes_detected"] == 0  # nothing changed, and the detector kept quiet


def test_a_run_too_short_for_the_reference_models_reports_none():
    run = _eval("--scenario", "translate5", "--steps", "2000")
    assert run["filter_oracle_bits_per_step"] is None  # was 1.008 bits against 7.6
    assert run["oracle_bits_per_step"] is None and run["marginal_bits_per_step"] is None


def test_bad_passes_or_steps_are_one_line():
    for args in (["--passes", "0"], ["--steps", "-5"]):
        out = subprocess.run([sys.executable, "-m", "hsmc", "eval", "--seeds", "0", *args],
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 2 and "--passes must be >= 1" in out.stderr
        assert "Traceback" not in out.stderr


def test_eval_sets_learner_fields_and_names_a_bad_one():
    run = _eval("--scenario", "translate2", "--steps", "4000", "--set", "n_levels=3",
                "--set", "reread_window=true")
    assert len(run["contexts_found"]) == 3  # one count per level
    out = subprocess.run([sys.executable, "-m", "hsmc", "eval", "--seeds", "0", "--set",
                          "bogus=1"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "unknown learner field 'bogus'" in out.stderr
    assert "Traceback" not in out.stderr
