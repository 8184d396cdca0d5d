"""``hsmc demo`` (what ``make demo`` runs): the simulator and the learner service on a private
loopback zenoh network in one process, a bounded run, recordings in ``recordings/``, a live
progress line and a final summary. It exercises the real service path (two zenoh sessions,
the bounded queue, BLOCK publishers), not a shortcut."""

from __future__ import annotations

import argparse
import logging
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..sinks.base import NullSink
from . import loopback
from .common import LearnerPool, add_learner_args, build_sinks, learner_config
from .zconfig import StopFlag

__all__ = ["register", "run", "ScoreSink"]

log = logging.getLogger("hsmc.demo")


def register(subparsers: Any) -> None:
    from ..sim.wall import PRESETS

    p = subparsers.add_parser(
        "demo",
        help="simulator + learner over local zenoh, with recordings and a summary",
        description="Run the simulator and the learner service over a loopback zenoh session, "
        "write recordings/demo.rrd and recordings/demo.mcap, print a summary.",
    )
    p.add_argument("--scenario", default="translate5", choices=sorted(PRESETS))
    p.add_argument("--steps", type=int, default=50_000, help="samples to simulate")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--batch", type=int, default=100, help="samples per message")
    p.add_argument("--rate", type=float, metavar="HZ", help="pace the simulator (default: max)")
    p.add_argument("--out", default="recordings", metavar="DIR", help="output directory")
    p.add_argument("--no-rrd", action="store_true", help="do not write demo.rrd")
    p.add_argument("--no-mcap", action="store_true", help="do not write demo.mcap")
    p.add_argument("--agent", default="robot1")
    add_learner_args(p)
    p.set_defaults(func=run)


class ScoreSink(NullSink):
    """Keeps level contexts and the truth by seq, to score the run at the end."""

    def __init__(self) -> None:
        self.seq: list[np.ndarray] = []
        self.ctx: list[np.ndarray] = []
        self.truth: dict[int, int] = {}

    def on_truth(self, agent, truth, payload, encoding) -> None:  # noqa: D102
        self.truth.update(zip(truth.seq.tolist(), truth.config.tolist(), strict=True))

    def on_estimates(self, agent, batch, est, payload, encoding) -> None:  # noqa: D102
        self.seq.append(np.asarray(batch.seq))
        self.ctx.append(np.asarray(est.contexts).reshape(len(batch), -1))

    def ari(self) -> list[float]:
        """Adjusted Rand index per level over the second half of the run (where estimated)."""
        from ..evaluation.metrics import adjusted_rand

        if not self.seq:
            return []
        seq = np.concatenate(self.seq)
        ctx = np.concatenate(self.ctx)
        known = np.array([s in self.truth for s in seq.tolist()])
        half = np.arange(len(seq)) >= len(seq) // 2
        out = []
        for level in range(ctx.shape[1]):
            m = known & half & (ctx[:, level] >= 0)
            if m.sum() < 2:
                out.append(float("nan"))
                continue
            truth = np.array([self.truth[s] for s in seq[m].tolist()])
            out.append(adjusted_rand(truth, ctx[m, level]))
        return out


def _recording_sinks(args: argparse.Namespace, out: Path) -> tuple[list[Any], dict[str, Path]]:
    """The rerun and MCAP sinks of the demo, and the files they write."""
    files = {name: out / f"demo.{name}" for name, skip in (("rrd", args.no_rrd),
                                                           ("mcap", args.no_mcap)) if not skip}
    meta = {"command": "demo", "scenario": args.scenario, "seed": str(args.seed)}
    sinks = build_sinks(
        str(files["rrd"]) if "rrd" in files else None,
        str(files["mcap"]) if "mcap" in files else None,
        metadata=meta, run_id=f"demo-{args.seed}",
    )
    return sinks, files


def run(args: argparse.Namespace) -> int:
    from .learner_service import LearnerService
    from .sim_cmd import publish_sim

    stop = StopFlag().install()
    if not getattr(args, "verbose", 0):  # keep the progress line readable
        logging.getLogger("hsmc").setLevel(logging.WARNING)
    try:
        pool = LearnerPool(learner_config(args.learner_set), recluster=args.recluster,
                           workers=args.recluster_workers, job_threads=args.job_threads)
    except ValueError as exc:
        print(f"hsmc demo: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sinks, files = _recording_sinks(args, out)
    stop.install()  # again: rerun's native SIGINT handler replaces ours
    score = ScoreSink()
    endpoint = loopback.endpoint(loopback.free_port())
    lsession = loopback.session(listen=endpoint)
    ssession = loopback.session(connect=endpoint)
    sim_stop = StopFlag()
    sim_kw = dict(
        scenario=args.scenario,
        agent=args.agent,
        rate=args.rate,
        steps=args.steps,
        seed=args.seed,
        batch=max(1, args.batch),
    )
    sim = threading.Thread(
        target=publish_sim, args=(ssession, sim_stop), kwargs=sim_kw, name="sim", daemon=True
    )
    t0 = time.monotonic()

    def progress(service: LearnerService) -> None:
        n = service.n_samples
        rate = n / max(time.monotonic() - t0, 1e-9)
        ctx = ""
        proc = service.processors.get(args.agent)
        if proc is not None:
            levels = proc.learner.summary().get("levels", [])
            ctx = " ".join(f"L{lv.get('level')}:{len(lv.get('contexts', {}))}" for lv in levels)
        print(
            f"\r[demo] {n:>7}/{args.steps} samples  {rate:>8.0f}/s  contexts {ctx}   ",
            end="",
            file=sys.stderr,
            flush=True,
        )

    try:
        service = LearnerService(
            lsession,
            pool.new,
            pool.load,
            pattern=args.agent,
            sinks=[*sinks, score],
            record_truth=True,
            name="demo",
        )
        service.start()
        sim.start()
        report = service.run(stop, max_samples=args.steps, on_tick=progress)
        progress(service)
        print(file=sys.stderr)
    finally:
        sim_stop.set()
        sim.join(timeout=5)
        ssession.close()
        lsession.close()
        pool.close()
    elapsed = time.monotonic() - t0
    _print_summary(args, report, score.ari(), elapsed, files)
    return 0 if report["samples"] >= args.steps or stop.is_set() else 1


def _print_summary(args, report, ari, elapsed, files) -> None:  # noqa: ANN001
    agent = report["agents"].get(args.agent, {})
    model = agent.get("model", {})
    stream = agent.get("stream", {})
    print(f"hsmc demo: scenario {args.scenario}, seed {args.seed}")
    print(
        f"  samples learned   {report['samples']} in {elapsed:.1f} s "
        f"({report['samples'] / max(elapsed, 1e-9):,.0f} samples/s end to end)"
    )
    for lv in model.get("levels", []):
        i = int(lv.get("level", 0)) - 1
        score = f", ARI vs truth {ari[i]:.3f}" if 0 <= i < len(ari) else ""
        print(f"  level {lv.get('level')} contexts  {len(lv.get('contexts', {}))}{score}")
    print(f"  prototypes        {model.get('n_prototypes')}")
    print(f"  dropped/malformed {stream.get('dropped', 0)}/{stream.get('malformed', 0)}")
    if "rrd" in files:
        print(f"  open it:          rerun {files['rrd']}")
    if "mcap" in files:
        print(f"  replay it:        hsmc learn --input {files['mcap']}")
