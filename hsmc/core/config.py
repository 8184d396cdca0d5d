"""The learner's one configuration: every field with its default, meaning and allowed values.

The defaults are what the learner runs with; ``k=None`` lets it choose the number of
contexts itself. Each field is checked on construction, one at a time, in the style of
scikit-learn's ``_parameter_constraints``: a bad value raises ``ValueError`` naming the
field, what it accepts and the value given (``n_prototypes must be an int >= 2, got
'abc'``). Rules between fields name both fields.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields, replace
from numbers import Integral, Real
from typing import Any

from .manifolds import NEAR_CUT

__all__ = ["LearnerConfig", "Interval", "describe_fields"]


POSITION_ROW_PRIOR = 100.0
COMMAND_ROW_PRIOR = 50.0


class Interval:
    """Numbers of one type in a range: ``Interval(Integral, 2, None)`` is an int >= 2;
    ``closed`` says which ends are included (``"left"``, ``"right"``, ``"both"``,
    ``"neither"``)."""

    def __init__(self, kind: type, low: float | None, high: float | None,
                 closed: str = "both") -> None:
        self.kind, self.low, self.high, self.closed = kind, low, high, closed

    def accepts(self, value: Any) -> bool:
        if isinstance(value, bool) or not isinstance(value, self.kind):
            return False
        if isinstance(value, Real) and not math.isfinite(value):  # NaN, inf
            return False
        lo_ok = self.low is None or (value >= self.low if self.closed in ("left", "both")
                                     else value > self.low)
        hi_ok = self.high is None or (value <= self.high if self.closed in ("right", "both")
                                      else value < self.high)
        return lo_ok and hi_ok

    def __str__(self) -> str:
        name = "an int" if self.kind is Integral else "a number"
        left = ">=" if self.closed in ("left", "both") else ">"
        right = "<=" if self.closed in ("right", "both") else "<"
        if self.high is None:
            return f"{name} >= {self.low}" if left == ">=" else f"{name} > {self.low}"
        if self.low is None:
            return f"{name} {right} {self.high}"
        lb = "[" if left == ">=" else "("
        rb = "]" if right == "<=" else ")"
        return f"{name} in {lb}{self.low}, {self.high}{rb}"


class _OneOf:
    def __init__(self, *options: str) -> None:
        self.options = options

    def accepts(self, value: Any) -> bool:
        return isinstance(value, str) and value in self.options

    def __str__(self) -> str:
        return "one of " + ", ".join(repr(o) for o in self.options)


class _Channels:
    """A list of distinct sensor channel indices (ints >= 0); empty: none."""

    def accepts(self, value: Any) -> bool:
        if not isinstance(value, (list, tuple)):
            return False
        ok = all(isinstance(v, Integral) and not isinstance(v, bool) and v >= 0 for v in value)
        return ok and len(set(value)) == len(value)

    def __str__(self) -> str:
        return "a list of distinct sensor channel indices (ints >= 0)"


class _Bool:
    def accepts(self, value: Any) -> bool:
        return isinstance(value, bool)

    def __str__(self) -> str:
        return "true or false"


def _spec(default: Any, meaning: str, *allowed: Any) -> Any:
    """A dataclass field with its one-line meaning and its allowed values (``None`` is
    allowed when listed)."""
    return field(default=default, metadata={"help": meaning, "allowed": allowed})


@dataclass(frozen=True)
class LearnerConfig:
    """Documented defaults. ``k=None``: the number of contexts is chosen automatically."""

    n_prototypes: int = _spec(150, "prototype states (discretization of the samples)",
                              Interval(Integral, 2, None))
    warmup: int = _spec(1000, "samples before the first prototypes", Interval(Integral, 1, None))
    block: int = _spec(100, "prototype update period, samples", Interval(Integral, 1, None))
    window: int = _spec(30000, "transitions kept for the graphs", Interval(Integral, 1, None))
    first_recluster: int = _spec(1000, "transitions before the first partition (then at "
                                 "2x, 4x, ... up to recluster_every)",
                                 Interval(Integral, 1, None))
    recluster_every: int = _spec(10000, "transitions between re-clusterings (doubles while "
                                 "stable, up to window)", Interval(Integral, 1, None))
    apply_delay: int = _spec(2000, "transitions between a trigger and its partition taking "
                             "effect", Interval(Integral, 0, None))
    min_apply_delay: int = _spec(0, "floor on that delay early in a stream, where it is "
                                 "early_apply_share of the transitions so far (at most "
                                 "apply_delay), and on the sooner delays: time for the job "
                                 "of a real-time stream, e.g. 1000 at 1 kHz (later partitions "
                                 "early on; README, Speed)", Interval(Integral, 0, None))
    early_apply_share: float = _spec(0.0625, "early in a stream a job takes effect this "
                                     "share of the transitions so far after its trigger "
                                     "(at most apply_delay, at least min_apply_delay): the "
                                     "anytime partitions (README, open world)",
                                     Interval(Real, 0, 1, closed="right"))
    k: int | None = _spec(None, "fixed number of level-1 contexts (null: chosen automatically)",
                          None, Interval(Integral, 1, None))
    k_max: int = _spec(16, "largest number of level-1 contexts considered",
                       Interval(Integral, 1, None))
    n_levels: int = _spec(2, "levels of contexts (level 1 and the meta-state levels above)",
                          Interval(Integral, 1, None))
    meta_threshold: float = _spec(2.0, "lift above which contexts join a meta-state",
                                  Interval(Real, 0, None))
    em_iter: int = _spec(10, "EM iterations of the final fit", Interval(Integral, 1, None))
    trans_prior: float | None = _spec(
        None, "prior weight (counts) of a transition row's back-off to its neighbours' rows "
        "(null: 100 when the motor is a position, 50 with commands)", None,
        Interval(Real, 0, None, closed="neither"))
    entry_prior: float = _spec(2.0, "prior weight of a context's entry distribution",
                               Interval(Real, 0, None, closed="neither"))
    seed: int = _spec(0, "random seed (k-means++ seeding, spectral step)",
                      Interval(Integral, 0, None))
    em_iter_search: int = _spec(5, "EM iterations per candidate k and held-out score",
                                Interval(Integral, 1, None))
    score_budget: int | None = _spec(
        12000, "transitions of the window a re-clustering's held-out scores read at most "
        "per command row (evenly spaced blocks; those since a detected change all, up to half "
        "of it; null: the whole window)", None, Interval(Integral, 1000, None))
    follow_mix: float | None = _spec(
        0.1, "share of the flat context weights in the learnt succession matrix (where a "
        "switch out of each context lands; null: no matrix, one weight per context)", None,
        Interval(Real, 0, 1))
    near_cut: float = _spec(
        NEAR_CUT, "conductance in the local-move graph under which a cut between two sides at "
        "the same motor positions makes them two manifolds (position mode; 0: only "
        "disjoint components)", Interval(Real, 0, 1))
    parsimony: bool = _spec(False, "one-standard-error rule towards fewer contexts when "
                            "choosing k", _Bool())
    min_share: float = _spec(0.01, "contexts with a smaller share of the window are pruned",
                             Interval(Real, 0, 1, closed="left"))
    neighbours: int = _spec(16, "nearest prototypes whose pooled rows a state's transition "
                            "row backs off to (0: off)", Interval(Integral, 0, None))
    change_threshold: float = _spec(64.0, "CUSUM of surprise above expectation (bits) that "
                                    "triggers an early re-clustering (0: off)",
                                    Interval(Real, 0, None))
    change_slack: float = _spec(0.5, "bits per transition of surprise above expectation "
                                "tolerated by the change detector", Interval(Real, 0, None))
    change_apply_delay: int | None = _spec(1000, "transitions between a re-clustering a "
                                           "detected change triggered and its partition "
                                           "taking effect (null: apply_delay; sooner than "
                                           "a scheduled one, as the world has moved on: "
                                           "README, open world)", None,
                                           Interval(Integral, 1, None))
    change_delay: int = _spec(1500, "transitions from a detected change to its re-clustering "
                              "(>= block)", Interval(Integral, 1, None))
    recall_seeds: bool = _spec(True, "a job after a detected change also tries the contexts "
                               "in effect with the transitions since the change that land "
                               "where a remembered context lived given back to it",
                               _Bool())
    recall_delay: int = _spec(800, "transitions from a detected change to a look at the "
                              "context memory: data since the change like a remembered "
                              "context more than like any in effect re-clusters then "
                              "(0: off)", Interval(Integral, 0, None))
    recall_apply_delay: int = _spec(1000, "transitions between that re-clustering and its "
                                    "partition taking effect", Interval(Integral, 1, None))
    memory: int = _spec(32, "contexts remembered after they leave the window, recognized "
                        "when they return (0: off)", Interval(Integral, 0, None))
    novelty: float = _spec(6.0, "a sample this many typical distances from every prototype "
                           "moves a spare prototype there (0: off)",
                           Interval(Real, 0, None))
    novelty_follow: float = _spec(0.05, "per block, how fast the novelty distance's typical "
                                  "distance follows the covered samples' median while novel "
                                  "samples take prototypes moved lately (regions trading "
                                  "them), back to the warm-up's once prototypes lie idle "
                                  "(0: the warm-up's, fixed)", Interval(Real, 0, 1))
    reread_window: bool | None = _spec(None, "the window keeps its samples and re-reads them "
                                       "when prototypes move to novel regions (else a moved "
                                       "state's past goes to the prototype now covering its "
                                       "old place; null: on with motor='position', off with "
                                       "commands)", None, _Bool())
    moved_usage: str | None = _spec(None, "the usage a prototype moved to a novel region "
                                    "starts with: 'median' (of the vocabulary: it competes "
                                    "as an equal, except while prototypes lie idle) or 'one' "
                                    "(least used of all, the first version's rule: the next "
                                    "one moved, so regions trade it; null: 'median' with "
                                    "motor='position', 'one' with commands)", None,
                                    _OneOf("median", "one"))
    settle: int = _spec(0, "blocks a prototype moved to a novel region is not moved again, "
                        "spares taken longest-unvisited first (0: the least used, the "
                        "first version's rule)", Interval(Integral, 0, None))

    narrow_search: bool = _spec(True, "while the window grows and the last partition held "
                                "(no change detected since), a re-clustering tries only the "
                                "previous k and its neighbours, not the coarse look lower",
                                _Bool())
    steady_refit: bool = _spec(True, "while the world is unchanged (no change detected, the "
                               "last partition held, the window full) a re-clustering only "
                               "re-fits the contexts in effect", _Bool())
    switch_landing: float = _spec(0.0, "share of where a switch lands that the state left "
                                  "decides (one chain's row restricted to the new context; "
                                  "the rest by its occupancy; 0: by occupancy alone)",
                                  Interval(Real, 0, 1))
    motor: str = _spec("position", "what the motor channel is: 'position' (the sensor is a "
                       "function of it, the paper's wall) or 'command' (a velocity or torque: "
                       "contexts are laws of how sensor states follow from state and command)",
                       _OneOf("position", "command"))
    n_commands: int = _spec(4, "command prototypes (motor='command': the command is "
                            "discretized into this many bins)", Interval(Integral, 1, None))
    robust_scale: bool = _spec(False, "winsorize each channel at 5 spreads before it is "
                               "scaled, so spikes, dropouts and rare flags cost a bounded "
                               "number of spreads (hsmc/core/scaling.py; off: the plain "
                               "decayed mean and standard deviation)", _Bool())
    change_channels: tuple[int, ...] = _spec(
        (), "sensor channels (0-based) whose change since the previous sample joins the sensor "
        "state: the channels a command acts on through their rate (a velocity under a torque "
        "or a force, whose change is the acceleration the command produces)", _Channels())

    def __post_init__(self) -> None:
        for f in fields(self):
            _check_field(f.name, getattr(self, f.name), f.metadata["allowed"])
        # JSON gives a list; a frozen config holds a tuple (hashable, one spelling)
        object.__setattr__(self, "change_channels", tuple(int(c) for c in self.change_channels))
        if self.warmup < self.n_prototypes:
            raise ValueError(f"warmup must be >= n_prototypes ({self.n_prototypes}), "
                             f"got {self.warmup}")
        if self.window < self.first_recluster:
            raise ValueError(f"window must be >= first_recluster ({self.first_recluster}), "
                             f"got {self.window}")
        if self.change_delay < self.block:
            raise ValueError(f"change_delay must be >= block ({self.block}), "
                             f"got {self.change_delay}")
        if self.k is not None and self.k > self.k_max:
            raise ValueError(f"k must be <= k_max ({self.k_max}), got {self.k}")
        if self.k is None and self.k_max < 2:
            raise ValueError(f"k_max must be >= 2 when k is null (k is chosen among at least "
                             f"two candidates), got {self.k_max}")

    @property
    def row_prior(self) -> float:
        """The row back-off weight in effect: ``trans_prior``, or by default 100 for a
        position (a row of the joint prototypes must not be sharpened by splitting a wall,
        see :mod:`hsmc.core.contexts`) and 50 with commands (rows are per command and
        back off first to the shared row of all contexts, so a context's own response to a
        command needs less data to count). Measured on the arm, rooms and pendulum
        worlds (README, "Beyond the wall")."""
        if self.trans_prior is not None:
            return float(self.trans_prior)
        return POSITION_ROW_PRIOR if self.motor == "position" else COMMAND_ROW_PRIOR

    @property
    def rereads(self) -> bool:
        """``reread_window`` in effect. By default on for a position and off with commands:
        there the command worlds moved both ways with it (arm ari_top per seed 0.870
        0.639 0.837 0.883 0.657 -> 0.870 0.640 0.420 0.824 0.839), while the wall worlds
        need it (README, "A vocabulary the new walls share")."""
        return self.motor == "position" if self.reread_window is None else self.reread_window

    @property
    def moved_start(self) -> str:
        """``moved_usage`` in effect: 'median' for a position, 'one' with commands (the
        command worlds' figures moved both ways with it, e.g. pendulum seed 1 0.771 ->
        0.320, rooms seed 1 0.974 -> 0.999)."""
        if self.moved_usage is not None:
            return self.moved_usage
        return "median" if self.motor == "position" else "one"

    @property
    def commands(self) -> int:
        """Command bins per sensor state: rows of a context's model per state (1 when the
        motor is a position; see :mod:`hsmc.core.discretizer`)."""
        return self.n_commands if self.motor == "command" else 1

    def replace(self, **changes: Any) -> LearnerConfig:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    @classmethod
    def from_items(cls, items: list[str], base: LearnerConfig | None = None) -> LearnerConfig:
        """A config from ``FIELD=VALUE`` strings (VALUE parsed as JSON when it can be, so
        ``k=null``, ``parsimony=true``, ``trans_prior=1.5``); ValueError names the field."""
        names = {f.name for f in fields(cls)}
        kwargs: dict[str, Any] = {}
        for item in items:
            key, sep, raw = item.partition("=")
            key = key.strip().replace("-", "_")
            if not sep:
                raise ValueError(f"{item!r}: expected FIELD=VALUE")
            if key not in names:
                known = ", ".join(f.name for f in fields(cls))
                raise ValueError(f"unknown learner field {key!r}; known: {known}")
            try:
                kwargs[key] = json.loads(raw)
            except json.JSONDecodeError:
                kwargs[key] = raw
        return replace(base, **kwargs) if base is not None else cls(**kwargs)


def config_from_options(items: list[str]) -> LearnerConfig:
    """A config from the ``--set FIELD=VALUE`` options of a command; ValueError says which
    option is wrong and what the field expects (``hsmc learn``, ``hsmc demo``, ``hsmc
    eval`` share it)."""
    try:
        return LearnerConfig.from_items(items)
    except ValueError as exc:
        raise ValueError(f"--set: {exc}") from None
    except TypeError:  # a value of the wrong type (e.g. n_prototypes=abc): name it
        for item in items:
            try:
                LearnerConfig.from_items([item])
            except (TypeError, ValueError):
                key = item.partition("=")[0].strip().replace("-", "_")
                default = getattr(LearnerConfig(), key, None)
                raise ValueError(
                    f"--set {item}: {key} expects {type(default).__name__} values such as "
                    f"{key}={json.dumps(default)} (the learner fields are listed in --help)"
                ) from None
        raise ValueError("--set: values of the wrong type (see the fields in --help)") from None


def _check_field(name: str, value: Any, allowed: tuple[Any, ...]) -> None:
    if value is None and None in allowed:
        return
    checks = [a for a in allowed if a is not None]
    if any(c.accepts(value) for c in checks):
        return
    what = " or ".join((["None"] if None in allowed else []) + [str(c) for c in checks])
    raise ValueError(f"{name} must be {what}, got {value!r}")


def describe_fields() -> str:
    """One line per field: name, default and meaning (for ``--help``)."""
    rows = [(f.name, json.dumps(f.default), f.metadata["help"]) for f in fields(LearnerConfig)]
    wn = max(len(r[0]) for r in rows)
    wd = max(len(r[1]) for r in rows)
    return "\n".join(f"  {n:<{wn}}  {d:<{wd}}  {h}" for n, d, h in rows)
