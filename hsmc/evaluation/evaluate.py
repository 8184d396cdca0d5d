"""``hsmc eval``: simulator -> learner in-process, scored against the ground truth, the
label-trained ceiling and the comparison methods (the paper's, a Gaussian HMM), on the
second half of each run. Any world of :func:`hsmc.sim.worlds.make_world` runs; the
learner is told the world's ``motor_kind`` (``LearnerConfig.motor``) unless ``--motor``
says otherwise."""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass

import numpy as np

from ..core.config import LearnerConfig, config_from_options
from ..core.learner import CHANGE_DETECTED, RECLUSTER, Learner
from ..sim.wall import parse_phases
from ..sim.worlds import is_wall, make_world, world_names
from . import openworld
from .comparisons import comparison_columns
from .hmm import require_hmmlearn
from .metrics import (
    adjusted_rand,
    eta_squared,
    filter_oracle,
    reference_bits,
    switch_latency,
)
from .table import format_table
from .trace import trace_of_parts
from .truth import distance_bins

__all__ = ["evaluate_run", "evaluate", "parse_seeds", "parse_baselines", "parse_channels",
           "register"]

METRICS = (
    "ari_level1", "ari_top", "bits_per_step", "marginal_bits_per_step",
    "oracle_bits_per_step", "filter_oracle_bits_per_step", "switch_latency", "eta2", "eta2_top",
    "paper_ari_state", "paper_ari_transition", "samples_per_s", "largest_share",
    "ari_last_phase", "ari_last_phase_top", "ari_last_phase_10k", "detection_latency_max",
    "confirmed_latency_max", "id_changes", "id_recall", "ceiling_ari_top",
    "filter_oracle_ari_top", "hmm_ari", "hmm_ari_3k",
)


MIN_REFERENCE = 2000  # samples the reference models (oracles, marginal) need to be fitted
COMMAND_WORLD_STEPS = 40000  # default run length of the command-driven worlds


@dataclass(frozen=True)
class RunSpec:
    scenario: str
    seed: int
    steps: int | None = None  # None: the world's schedule, or 60 000 (40 000: command worlds)
    batch: int = 100
    k: int | None = None
    sigma_m: float | None = None
    baseline: bool = True  # the paper's method
    hmm: bool = False  # the Gaussian HMM baseline (needs the baselines extra)
    motor: str | None = None  # LearnerConfig.motor; None: the world's motor_kind
    change_channels: tuple[int, ...] | None = None  # None: the world's change_channels
    passes: int = 1  # the same stream fed this many times (scored on the last pass)
    phases: str | None = None  # override the world's schedule ("40000:0,1,2;40000:0-4")
    trace_every: int = 0  # > 0: add run["trace"], every n-th sample of the scored pass


def parse_seeds(text: str) -> list[int]:
    """'0-4' -> [0..4]; '1,3,5' -> [1, 3, 5]."""
    out: list[int] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out.extend(range(int(a), int(b) + 1) if b else [int(a)])
    return out


def parse_channels(text: str | None) -> tuple[int, ...] | None:
    """'2' -> (2,); '0,2' -> (0, 2); 'none' -> (); None -> None (the world's own)."""
    if text is None:
        return None
    if text.strip().lower() == "none":
        return ()
    return tuple(int(c) for c in text.split(","))


def parse_baselines(text: str) -> set[str]:
    """'paper,hmm' -> {'paper', 'hmm'}; 'none' -> set(). Unknown names raise ValueError."""
    names = {p.strip() for p in text.split(",") if p.strip()}
    bad = names - {"paper", "hmm", "none"}
    if bad or not names:
        raise ValueError(f"bad --baseline {text!r}: use paper, hmm, none or paper,hmm")
    return names - {"none"}


def evaluate_run(spec: RunSpec, learner_config: LearnerConfig | None = None) -> dict:
    """One seeded run; metrics over its second half. With ``spec.trace_every`` the run
    also holds ``"trace"``: a :class:`~hsmc.evaluation.trace.Trace` of the last pass, for
    ``--plot`` (not JSON; the metrics do not depend on it)."""
    world, world_cfg, steps = _world(spec)
    chunk = world.step(steps)
    cfg = learner_config or LearnerConfig()
    if spec.k is not None:
        cfg = cfg.replace(k=spec.k)
    motor_kind = spec.motor or world.motor_kind
    if cfg.motor != motor_kind:
        cfg = cfg.replace(motor=motor_kind)
    if spec.change_channels is not None:
        cfg = cfg.replace(change_channels=spec.change_channels)
    elif not cfg.change_channels and world.change_channels:
        cfg = cfg.replace(change_channels=world.change_channels)
    learner = Learner(cfg)
    motor = np.tile(chunk.motor, (spec.passes, 1))
    sensor = np.tile(chunk.sensor, (spec.passes, 1))
    total = len(motor)
    t0 = time.perf_counter()
    parts = [learner.learn_many(motor[i : i + spec.batch], sensor[i : i + spec.batch])
             for i in range(0, total, spec.batch)]
    elapsed = time.perf_counter() - t0
    ctx = np.vstack([p.contexts for p in parts])[total - steps :]  # the last pass
    states = np.concatenate([p.states for p in parts])[total - steps :]
    surprise = np.concatenate([p.surprise for p in parts])[total - steps :]
    half = steps // 2 if spec.passes == 1 else 0
    h = slice(half, None)
    continuous = world_cfg is not None and world_cfg.continuous
    truth = distance_bins(chunk.d, world_cfg.distance_range) if continuous else chunk.config
    w0 = int(np.argmax(states >= 0))  # reference models learn from the same samples
    sw, tw = states[w0:], truth[w0:]
    ref_half = max(half - w0, steps // 2 - w0)
    # the reference models are fitted on the samples between the warm-up and the half;
    # with fewer than MIN_REFERENCE of them their figures would mean nothing: None
    fit_refs = ref_half >= MIN_REFERENCE
    marginal, oracle = (reference_bits(sw, tw, cfg.n_prototypes, ref_half, cfg.commands) if fit_refs
                        else (None, None))
    nbrs = learner.protos.neighbours(cfg.neighbours) if cfg.neighbours else None
    filt = (filter_oracle(sw, tw, cfg.n_prototypes, ref_half, trans_prior=cfg.row_prior,
                          entry_prior=cfg.entry_prior, neighbours=nbrs,
                          commands=cfg.commands) if fit_refs else None)
    labelled = not continuous and len(np.unique(tw[:ref_half])) > 1  # ARI needs >1 label
    summary = learner.summary()
    run = {
        "scenario": spec.scenario, "seed": spec.seed, "steps": steps, "passes": spec.passes,
        "ari_level1": adjusted_rand(truth[h], ctx[h, 0]),
        "ari_top": adjusted_rand(truth[h], ctx[h, -1]),
        "contexts_found": [len(lv["contexts"]) for lv in summary["levels"]],
        "bits_per_step": float(np.mean(surprise[h])),
        "marginal_bits_per_step": marginal,
        "oracle_bits_per_step": oracle,
        "filter_oracle_bits_per_step": filt[0] if filt else None,
        "filter_oracle_ari_top": filt[1] if filt and labelled else None,
        "switch_latency": switch_latency(truth[h], ctx[h, -1]),
        "eta2": eta_squared(ctx[h, 0], chunk.d[h]) if continuous else None,
        "eta2_top": eta_squared(ctx[h, -1], chunk.d[h]) if continuous else None,
        "samples_per_s": total / elapsed,
        "motor": motor_kind,
        **_job_counts(learner.pop_events()),
    }
    run.update(_open_world(truth, ctx, world_cfg, h, continuous))
    run.update(comparison_columns(
        np.hstack([chunk.motor, chunk.sensor]), truth, world.n_contexts, seed=spec.seed,
        config=cfg, paper=spec.baseline and not continuous, hmm=spec.hmm and not continuous))
    if spec.trace_every > 0:
        starts = world_cfg.phase_starts() if world_cfg is not None and world_cfg.phases else ()
        run["trace"] = trace_of_parts(parts, total - steps, spec.trace_every, truth, starts)
    return run


def _job_counts(events: list[dict]) -> dict:
    """How often the run's change detector fired and how many partitions took effect
    (all passes): a stationary world's detections are false alarms, and each costs a
    sooner job, which is what the speed of a run is made of."""
    return {"changes_detected": sum(e["kind"] == CHANGE_DETECTED for e in events),
            "reclusterings": sum(e["kind"] == RECLUSTER for e in events)}


def _world(spec: RunSpec):
    """(world, its WorldConfig for a wall preset else None, steps of one pass)."""
    if not is_wall(spec.scenario):
        if spec.sigma_m is not None or spec.phases:
            raise ValueError(f"--sigma-m and --phases are wall-world options; {spec.scenario!r} "
                             "is not a wall preset")
        return make_world(spec.scenario, spec.seed), None, spec.steps or COMMAND_WORLD_STEPS
    over: dict = {} if spec.sigma_m is None else {"sigma_m": spec.sigma_m}
    if spec.phases:
        over["phases"] = parse_phases(spec.phases)
    world = make_world(spec.scenario, spec.seed, **over)
    world_cfg = world.config
    steps = spec.steps or (sum(n for n, _ in world_cfg.phases) if world_cfg.phases else 60000)
    return world, world_cfg, steps


def _open_world(truth, ctx, world_cfg, h, continuous) -> dict:
    """Accuracy over time (top level), and for scheduled worlds the last phase (both
    levels), detection latency and id recall (level 1: the contexts themselves; a level
    above may rightly group the configurations of one phase). See
    :mod:`hsmc.evaluation.openworld`."""
    top, l1 = ctx[:, -1], ctx[:, 0]
    out: dict = {"ari_curve": [round(v, 4) for v in openworld.ari_curve(truth, top)],
                 "ari_curve_level1": [round(v, 4) for v in openworld.ari_curve(truth, l1)],
                 "largest_share": openworld.largest_share(top[h]),
                 "ari_last_phase": None, "ari_last_phase_top": None, "ari_last_phase_10k": None,
                 "detection_latency": None, "detection_latency_max": None,
                 "confirmed_latency": None, "confirmed_latency_max": None, "id_changes": None,
                 "id_recall": None}
    if continuous or world_cfg is None or len(world_cfg.phases) < 2:  # one phase: no change
        return out
    starts = [int(v) for v in world_cfg.phase_starts()]
    a, b = starts[-1] + 3000, starts[-1] + 10000
    if a < len(truth):  # (None when the last phase is shorter than the settling time)
        out["ari_last_phase"] = adjusted_rand(truth[a:], l1[a:])
        out["ari_last_phase_top"] = adjusted_rand(truth[a:], top[a:])
    if b < len(truth):
        out["ari_last_phase_10k"] = adjusted_rand(truth[b:], l1[b:])
    onsets = openworld.detection_latency(truth, l1, start=starts[0])
    for name, lat in (("detection_latency", onsets),
                      ("confirmed_latency", openworld.confirmed_latency(truth, l1, starts[0]))):
        out[name] = {str(c): v for c, v in lat.items()}
        if lat:
            out[f"{name}_max"] = None if None in lat.values() else float(max(lat.values()))
    out["id_changes"] = openworld.id_changes(truth, l1, starts[0], onsets)
    out["id_recall"] = openworld.id_recall(truth, l1, starts)
    return out


def median(runs: list[dict]) -> dict:
    out: dict = {}
    for key in METRICS:
        vals = [r[key] for r in runs if r.get(key) is not None and np.isfinite(r[key])]
        out[key] = float(np.median(vals)) if vals else None
    found = np.array([r["contexts_found"] for r in runs])
    out["contexts_found"] = np.median(found, axis=0).tolist()
    return out


def evaluate(scenario: str, seeds: list[int], config: LearnerConfig | None = None,
             **kw) -> dict:
    runs = []
    for i, s in enumerate(seeds):
        t0 = time.perf_counter()
        runs.append(evaluate_run(RunSpec(scenario, s, **kw), config))
        print(f"hsmc eval: {scenario} seed {s} done ({i + 1}/{len(seeds)}, "
              f"{time.perf_counter() - t0:.0f} s, ari_top {runs[-1]['ari_top']:.3f})",
              file=sys.stderr, flush=True)
    return {"runs": runs, "median": median(runs)}


def run(args: argparse.Namespace) -> int:
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError:
        print(f"hsmc eval: bad --seeds {args.seeds!r} (use 0-4 or 1,2,3)", file=sys.stderr)
        return 2
    if args.passes < 1 or (args.steps is not None and args.steps < 200):
        print("hsmc eval: --passes must be >= 1 and --steps >= 200 (the learner's warm-up "
              "alone is 1 000 samples)", file=sys.stderr)
        return 2
    try:
        channels = parse_channels(args.change_channels)
    except ValueError:
        print(f"hsmc eval: bad --change-channels {args.change_channels!r} (use 2 or 0,2, or "
              "none)", file=sys.stderr)
        return 2
    try:
        config = config_from_options(args.learner_set)
        if args.plot:
            from .plot import require_pyplot

            require_pyplot()  # fail before the runs, not after them
        baselines = parse_baselines("none" if args.no_baseline else args.baseline)
        if "hmm" in baselines:
            require_hmmlearn()  # fail before the runs, not after them
        result = evaluate(args.scenario, seeds, config, steps=args.steps, k=args.k,
                          sigma_m=args.sigma_m, baseline="paper" in baselines,
                          hmm="hmm" in baselines, motor=args.motor,
                          change_channels=channels,
                          passes=args.passes, phases=args.phases,
                          trace_every=10 if args.plot else 0)
        traces = [r.pop("trace") for r in result["runs"] if "trace" in r]
        if args.plot:
            from .plot import plot_eval

            plot_eval(result, traces, args.plot)
            print(f"hsmc eval: wrote {args.plot}", file=sys.stderr)
    except (ValueError, OSError, ImportError) as exc:  # ImportError: no plot extra
        print(f"hsmc eval: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(result))
    else:
        scored = "last pass scored" if args.passes > 1 else "second half scored"
        print(f"{args.scenario} ({result['runs'][0]['steps']} steps, {scored})")
        print(format_table(result))
    return 0


def register(sub) -> None:
    p = sub.add_parser(
        "eval", help="score the learner on the simulator vs ground truth",
        description="Run the simulator into the learner in-process, for each seed, and "
        "score the estimates against the ground truth (second half of each run, or the "
        "last pass): ARI per level, bits per step against three reference models, the "
        "paper's batch method, and for scheduled worlds the open-world metrics. Defaults: "
        "5 seeds x 60 000 steps; one progress line per seed on stderr.")
    p.add_argument("--scenario", choices=world_names(), default="translate5",
                   help="the world: a wall preset or a command-driven world (arm, rooms, "
                   "pendulum, car; those two need the worlds extra) (default translate5)")
    p.add_argument("--seeds", default="0-4", help="seeds to run, e.g. 0-4 or 1,3,5 (default 0-4)")
    p.add_argument("--steps", type=int, default=None,
                   help="steps per pass (default: the scenario's schedule, else 60000; "
                   f"{COMMAND_WORLD_STEPS} for arm, rooms, pendulum, car)")
    p.add_argument("--passes", type=int, default=1,
                   help="feed the same stream N times; score the last pass")
    p.add_argument("--phases", default=None,
                   help="schedule of active configurations, e.g. '40000:0,1,2;40000:0-4'")
    p.add_argument("--k", type=int, default=None, help="fix the number of level-1 contexts")
    p.add_argument("--sigma-m", type=float, default=None, help="override the motor step")
    p.add_argument("--baseline", default="paper",
                   help="comparison methods, comma-separated: paper (the paper's batch "
                   "method), hmm (hmmlearn GaussianHMM with k and 3k states; needs the "
                   "baselines extra), none (default paper)")
    p.add_argument("--no-baseline", action="store_true", help="same as --baseline none")
    p.add_argument("--motor", choices=["position", "command"], default=None,
                   help="LearnerConfig.motor for the learner (default: the world's own, "
                   "'position' at the wall, 'command' in arm, rooms, pendulum, car)")
    p.add_argument("--change-channels", default=None, metavar="LIST",
                   help="LearnerConfig.change_channels: sensor channels whose change joins "
                   "the state, e.g. 2 or 0,2, or none (default: the world's own; the "
                   "pendulum declares its angular velocity, 2)")
    p.add_argument("--set", dest="learner_set", action="append", default=[],
                   metavar="FIELD=VALUE", help="set a learner field, as on hsmc learn (e.g. "
                   "reread_window=true, settle=30), repeatable")
    p.add_argument("--json", action="store_true", help="one JSON object: runs, median")
    p.add_argument("--plot", metavar="OUT.png", default=None,
                   help="draw the per-block ARI curves and the first seed's level-1 "
                   "posterior over time (needs the plot extra: pip install 'hsmc[plot]')")
    p.set_defaults(func=run)
