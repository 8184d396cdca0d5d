"""``hsmc learn``: the learner service over zenoh, or offline from an MCAP recording
(``--input FILE.mcap``, no zenoh) through the very same processing step."""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from typing import Any

from .common import LearnerPool, add_learner_args, build_sinks, learner_config
from .zconfig import ConfigError, StopFlag, add_zenoh_args, open_session

__all__ = ["register", "run", "run_offline"]

log = logging.getLogger("hsmc.learn")


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "learn",
        help="the learner service (zenoh), or offline from an MCAP file",
        description="Learn from hsmc/<agent>/samples and publish hsmc/<agent>/estimates and "
        "events; answer hsmc/<agent>/model. One learner per agent, created on its first "
        "sample. With --input, learn offline from an MCAP recording (no zenoh).",
    )
    who = p.add_mutually_exclusive_group()
    who.add_argument("--agent", metavar="ID", help="serve this agent only")
    who.add_argument(
        "--agents",
        metavar="PATTERN",
        default="*",
        help="zenoh key-expression chunk of the agents to serve (default '*': all)",
    )
    p.add_argument("--input", metavar="FILE.mcap", help="learn offline from a recording")
    p.add_argument("--rrd", metavar="PATH", help="write a rerun recording")
    p.add_argument("--rerun-connect", metavar="URL", help="stream to a live rerun viewer")
    p.add_argument("--mcap", metavar="PATH", help="record samples, estimates and events")
    p.add_argument("--checkpoint", metavar="DIR", help="checkpoint directory")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue from --checkpoint (an error if there is no checkpoint there)",
    )
    p.add_argument(
        "--resume-if-present",
        action="store_true",
        help="with --resume: start fresh when --checkpoint holds no checkpoint yet",
    )
    p.add_argument(
        "--max-agents",
        type=int,
        default=None,
        metavar="N",
        help="serve at most N agents; messages of further agents are refused and counted "
        "(default 256)",
    )
    p.add_argument(
        "--checkpoint-every",
        type=float,
        default=30.0,
        metavar="S",
        help="seconds between periodic checkpoints (default 30)",
    )
    p.add_argument(
        "--max-samples",
        type=int,
        metavar="N",
        help="stop after N samples (a resumed checkpoint's count too)",
    )
    p.add_argument("--max-duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument(
        "--idle-exit",
        type=float,
        metavar="S",
        help="stop after S seconds without input (once input has started)",
    )
    p.add_argument(
        "--queue",
        type=int,
        default=1024,
        metavar="N",
        help="bounded queue of messages between zenoh and the learner (default 1024)",
    )
    p.add_argument(
        "--queue-block",
        type=float,
        default=1.0,
        metavar="S",
        help="when the queue is full, hold zenoh's delivery up to S seconds (back-pressure "
        "to BLOCK publishers) before dropping and counting (default 1)",
    )
    truth = p.add_mutually_exclusive_group()
    truth.add_argument(
        "--record-truth",
        action="store_true",
        help="pass hsmc/<agent>/truth to the sinks (the default when --mcap/--rrd is given; "
        "recording only, never learned)",
    )
    truth.add_argument(
        "--no-record-truth", action="store_true", help="do not subscribe to the truth"
    )
    p.add_argument("--name", help="instance name for the liveliness token")
    add_learner_args(p)
    add_zenoh_args(p)
    p.set_defaults(func=run)


def _agents_pattern(args: argparse.Namespace) -> str:
    return args.agent if args.agent else args.agents


def _matches(pattern: str, agent: str) -> bool:
    import zenoh

    return zenoh.KeyExpr(f"hsmc/{pattern}/x").intersects(zenoh.KeyExpr(f"hsmc/{agent}/x"))


def run_offline(
    args: argparse.Namespace, pool: LearnerPool, sinks: list[Any], stop: StopFlag | None = None
) -> dict[str, Any]:
    """Feed an MCAP recording through the service's dispatch (:class:`Agents`), without
    zenoh: samples learned in log-time order, truth forwarded to the sinks, everything
    else ignored. Returns the service's report."""
    from ..mcap.reader import iter_mcap
    from ..wire import keys
    from .processor import Agents

    pattern = _agents_pattern(args)
    from .processor import MAX_AGENTS

    agents = Agents(pool.new, sinks, args.max_agents or MAX_AGENTS)
    t0 = time.monotonic()
    try:
        timed = [s for s in sinks if hasattr(s, "set_times")]
        for key, payload, encoding, log_t, pub_t in iter_mcap(args.input, publish_time=True):
            for s in timed:  # recordings keep the input's log and publish times
                s.set_times(log_t, pub_t)
            if stop is not None and stop.is_set():
                log.warning("interrupted after %d samples", agents.n_samples)
                break
            agent, channel = keys.split(key) or ("", "")
            if channel not in (keys.SAMPLES, keys.TRUTH) or not _matches(pattern, agent):
                continue
            if channel == keys.TRUTH:
                agents.truth(agent, payload, encoding)
                continue
            proc = agents.admit(agent, payload, encoding)
            if proc is not None:
                proc.process(payload, encoding)
            if args.max_samples is not None and agents.n_samples >= args.max_samples:
                break
    finally:
        for s in sinks:
            s.close()
    return agents.report(time.monotonic() - t0)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``hsmc learn``; prints a JSON report on stdout at the end."""
    from .learner_service import LearnerService

    if args.resume and not args.checkpoint:
        print("hsmc learn: --resume needs --checkpoint DIR", file=sys.stderr)
        return 2
    if args.resume_if_present and not args.resume:
        args.resume = bool(args.checkpoint)
    if args.max_agents is not None and args.max_agents < 1:
        print("hsmc learn: --max-agents must be >= 1", file=sys.stderr)
        return 2
    try:
        pool = LearnerPool(learner_config(args.learner_set), recluster=args.recluster,
                           workers=args.recluster_workers, job_threads=args.job_threads)
    except ValueError as exc:
        print(f"hsmc learn: {exc}", file=sys.stderr)
        return 2
    stop = StopFlag().install()
    try:
        sinks = build_sinks(
            args.rrd,
            args.mcap,
            args.rerun_connect,
            metadata={"command": "learn", "config": " ".join(args.learner_set)},
        )
    except (OSError, ValueError) as exc:
        print(f"hsmc learn: {exc}", file=sys.stderr)
        pool.close()
        return 2
    stop.install()  # again: rerun's native SIGINT handler replaces ours
    try:
        if args.input:
            try:
                report = run_offline(args, pool, sinks, stop)
            except ValueError as exc:  # corrupt/truncated recording: one line, no traceback
                print(f"hsmc learn: {exc}", file=sys.stderr)
                return 1
        else:
            try:
                session = open_session(args)
            except ConfigError as exc:
                for s in sinks:
                    s.close()
                print(f"hsmc learn: {exc}", file=sys.stderr)
                return 2
            try:
                service = LearnerService(
                    session,
                    pool.new,
                    pool.load,
                    pattern=_agents_pattern(args),
                    sinks=sinks,
                    queue_size=args.queue,
                    queue_block=args.queue_block,
                    checkpoint=args.checkpoint,
                    checkpoint_every=args.checkpoint_every,
                    resume=args.resume,
                    record_truth=not args.no_record_truth
                    and bool(args.record_truth or sinks),
                    name=args.name,
                    resume_if_present=args.resume_if_present,
                    max_agents=args.max_agents,
                )
                service.start()
                log.info("learning from hsmc/%s/samples", _agents_pattern(args))
                report = service.run(
                    stop,
                    max_samples=args.max_samples,
                    max_duration=args.max_duration,
                    idle_exit=args.idle_exit,
                    on_tick=_log_progress(),
                )
            except ValueError as exc:
                print(f"hsmc learn: {exc}", file=sys.stderr)
                return 2
            finally:
                session.close()
    finally:
        pool.close()
    print(json.dumps(report), flush=True)
    log.info("learned %d samples in %.1f s", report["samples"], report["seconds"])
    return 0


def _log_progress(every: float = 10.0) -> Any:
    last = [time.monotonic()]

    def tick(service: Any) -> None:
        now = time.monotonic()
        if now - last[0] >= every:
            last[0] = now
            log.info("%d samples, %d agent(s)", service.n_samples, len(service.processors))

    return tick
