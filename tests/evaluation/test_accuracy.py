"""The targets of the library, on shorter runs than ``hsmc eval`` (20 000 steps, the
second half scored), with margins below what these seeds measure (README table)."""

import numpy as np
import pytest

from hsmc.evaluation.evaluate import RunSpec, evaluate_run


@pytest.fixture(scope="module")
def rotate():
    return evaluate_run(RunSpec("translate-rotate-3x2", seed=0, steps=20000))


def test_translate5_contexts_found_without_k():
    runs = [evaluate_run(RunSpec("translate5", seed=s, steps=20000, baseline=False))
            for s in (0, 1, 2)]
    # measured 0.734 / 1.000 / 0.987 (all >= 0.996 over 60 000 steps)
    assert np.median([r["ari_top"] for r in runs]) >= 0.93
    for r in runs:
        assert r["contexts_found"][-1] == 5
        # the 60 000-step target is +0.15 (measured +0.02); these short runs are still
        # refining their contexts in the scored half: measured +0.15 to +0.19
        assert r["bits_per_step"] <= r["filter_oracle_bits_per_step"] + 0.25
        assert r["bits_per_step"] < r["marginal_bits_per_step"] - 0.1  # measured 0.16-0.24


def test_rotate_beats_the_papers_method(rotate):
    assert rotate["ari_top"] >= 0.88  # measured 0.922 (0.943 over 60 000 steps)
    assert rotate["contexts_found"][-1] == 6
    assert rotate["ari_top"] > rotate["paper_ari_transition"]  # k given to the paper's
    assert rotate["ari_top"] > rotate["paper_ari_state"] + 0.2
    assert rotate["bits_per_step"] <= rotate["filter_oracle_bits_per_step"] + 0.15


def test_continuous_contexts_explain_the_wall_distance():
    r = evaluate_run(RunSpec("translate-continuous", seed=0, steps=20000))
    assert r["eta2"] >= 0.90  # measured 0.960
    assert r["eta2_top"] < r["eta2"]  # meta-states group nearby distances: coarser
    assert r["paper_ari_state"] is None


def test_fixed_k_is_respected():
    r = evaluate_run(RunSpec("translate5", seed=1, steps=12000, k=5, baseline=False))
    assert r["contexts_found"][0] == 5
