"""LearnerConfig: the one configuration, validated field by field with the field's name,
its allowed values and the bad value in the message; its fields reach the re-clustering."""

import re
import subprocess
import sys
from dataclasses import fields

import numpy as np
import pytest

from hsmc import Learner, LearnerConfig
from hsmc.core import recluster as recluster_mod
from hsmc.sim import WallWorld, preset


def test_defaults_are_what_runs():
    c = LearnerConfig()
    assert (c.n_prototypes, c.warmup, c.window, c.k, c.n_levels) == (150, 1000, 30000, None, 2)
    assert (c.row_prior, c.entry_prior, c.em_iter, c.em_iter_search) == (100.0, 2.0, 10, 5)
    assert c.trans_prior is None and c.replace(motor="command").row_prior == 50.0
    assert c.replace(motor="command", trans_prior=7.0).row_prior == 7.0
    assert (c.parsimony, c.min_share) == (False, 0.01)


@pytest.mark.parametrize("name, value, message", [
    ("n_prototypes", "abc", "n_prototypes must be an int >= 2, got 'abc'"),
    ("n_prototypes", 1, "n_prototypes must be an int >= 2, got 1"),
    ("n_prototypes", 150.0, "n_prototypes must be an int >= 2, got 150.0"),
    ("block", 0, "block must be an int >= 1, got 0"),
    ("apply_delay", -1, "apply_delay must be an int >= 0, got -1"),
    ("k", 0, "k must be None or an int >= 1, got 0"),
    ("k", "five", "k must be None or an int >= 1, got 'five'"),
    ("n_levels", True, "n_levels must be an int >= 1, got True"),
    ("trans_prior", 0.0, "trans_prior must be None or a number > 0, got 0.0"),
    ("entry_prior", float("inf"), "entry_prior must be a number > 0, got inf"),
    ("min_share", 1.0, "min_share must be a number in [0, 1), got 1.0"),
    ("parsimony", 1, "parsimony must be true or false, got 1"),
    ("seed", -3, "seed must be an int >= 0, got -3"),
])
def test_each_field_is_checked_by_name(name, value, message):
    with pytest.raises(ValueError) as exc:
        LearnerConfig(**{name: value})
    assert str(exc.value) == message


@pytest.mark.parametrize("kw, names", [
    ({"n_prototypes": 500, "warmup": 100}, ("warmup", "n_prototypes")),
    ({"window": 1000, "first_recluster": 3000}, ("window", "first_recluster")),
    ({"k": 20}, ("k", "k_max")),
    ({"k_max": 1}, ("k_max", "k")),
])
def test_rules_between_fields_name_both(kw, names):
    with pytest.raises(ValueError) as exc:
        LearnerConfig(**kw)
    assert all(n in str(exc.value) for n in names)


def test_every_field_has_a_meaning_and_accepts_its_default():
    for f in fields(LearnerConfig):
        assert f.metadata["help"] and f.metadata["allowed"]
    assert LearnerConfig(k=3, k_max=3, parsimony=True, min_share=0.0) == \
        LearnerConfig().replace(k=3, k_max=3, parsimony=True, min_share=0.0)


def test_from_items_parses_json_values_and_names_unknown_fields():
    c = LearnerConfig.from_items(["k=5", "parsimony=true", "trans_prior=1.5", "k_max=8"])
    assert (c.k, c.parsimony, c.trans_prior, c.k_max) == (5, True, 1.5, 8)
    assert LearnerConfig.from_items(["k=null"]).k is None
    with pytest.raises(ValueError, match="unknown learner field 'bogus'"):
        LearnerConfig.from_items(["bogus=1"])
    with pytest.raises(ValueError, match="expected FIELD=VALUE"):
        LearnerConfig.from_items(["k"])


def test_search_fields_reach_the_k_search(monkeypatch):
    seen = []
    real = recluster_mod._search_k

    def spy(score, k_hint, k_max, parsimony, *rest):
        seen.append(parsimony)
        return real(score, k_hint, k_max, parsimony, *rest)

    monkeypatch.setattr(recluster_mod, "_search_k", spy)
    c = WallWorld(preset("translate5"), seed=2).step(5000)
    for parsimony in (False, True):
        lr = Learner(parsimony=parsimony, n_prototypes=60, warmup=400, first_recluster=1500,
                     window=4000, apply_delay=50)
        lr.learn_many(c.motor, c.sensor)
        assert lr.version >= 1
        assert seen and set(seen) == {parsimony}
        seen.clear()


def test_parsimony_takes_the_smallest_k_within_one_standard_error():
    # per-transition held-out scores: k=4 is best on average, k=3 within one standard error
    means = {2: -3.0, 3: -2.02, 4: -2.0, 5: -2.1, 6: -2.2, 8: -2.5, 12: -2.7, 16: -2.9}

    def score(k):
        noise = np.random.default_rng(k).normal(0.0, 0.5, 400)
        return means.get(k, -3.5) + noise - noise.mean()

    assert recluster_mod._search_k(score, None, 16, False)[0] == 4
    assert recluster_mod._search_k(score, None, 16, True)[0] == 3


def test_learn_help_lists_the_fields_and_bad_values_are_one_line():
    out = subprocess.run([sys.executable, "-m", "hsmc", "learn", "--help"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0
    for f in fields(LearnerConfig):
        assert f"  {f.name} " in out.stdout
    assert re.search(r"parsimony +false", out.stdout)
    bad = subprocess.run([sys.executable, "-m", "hsmc", "learn", "--set", "n_prototypes=abc",
                          "--input", "none.mcap"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert bad.stderr.strip() == \
        "hsmc learn: --set: n_prototypes must be an int >= 2, got 'abc'"
