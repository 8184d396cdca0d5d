"""``hsmc sim``: the bundled simulator (a wall preset or a command-driven world: arm,
rooms, pendulum) as a zenoh publisher of
``hsmc/<agent>/samples`` (and its ground truth on ``hsmc/<agent>/truth``)."""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from typing import Any

from .zconfig import ConfigError, StopFlag, add_zenoh_args, open_session

__all__ = ["register", "run", "publish_sim"]

log = logging.getLogger("hsmc.sim")


def register(subparsers: Any) -> None:
    from ..sim.worlds import world_names

    p = subparsers.add_parser(
        "sim",
        help="the simulator publisher",
        description="Publish simulated samples (a wall preset, or arm, rooms, pendulum) on "
        "hsmc/<agent>/samples (BLOCK congestion control: nothing is silently dropped) and "
        "the truth on hsmc/<agent>/truth.",
    )
    p.add_argument("--scenario", "--world", default="translate5", choices=world_names(),
                   help="simulated world: a wall preset or arm, rooms, pendulum (the "
                   "pendulum needs the worlds extra) (default translate5)")
    p.add_argument("--agent", default="robot1", metavar="ID",
                   help="agent id: publishes on hsmc/ID/samples (default robot1)")
    rate = p.add_mutually_exclusive_group()
    rate.add_argument(
        "--rate", type=float, default=100.0, metavar="HZ", help="samples per second (default 100)"
    )
    rate.add_argument("--max-rate", action="store_true", help="publish as fast as possible")
    p.add_argument("--steps", type=int, metavar="N", help="stop after N samples (default: run)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the world (default 0)")
    p.add_argument("--batch", type=int, default=1, metavar="B", help="samples per message")
    p.add_argument("--encoding", choices=["protobuf", "json"], default="protobuf",
                   help="payload encoding (default protobuf)")
    p.add_argument("--no-truth", action="store_true", help="do not publish the truth")
    p.add_argument("--sigma-m", type=float, metavar="RAD", help="override the motor step")
    p.add_argument("--phases", metavar="SCHEDULE",
                   help="active configurations per phase, e.g. '40000:0,1,2;40000:0-4' "
                        "(overrides the scenario's schedule)")
    p.add_argument(
        "--wait-subscriber",
        type=float,
        default=10.0,
        metavar="S",
        help="wait up to S seconds for a subscriber before publishing (default 10)",
    )
    p.add_argument(
        "--linger",
        type=float,
        default=10.0,
        metavar="S",
        help="at the end, wait up to S seconds for a learner to acknowledge the last sample "
        "(default 10; 0: do not wait)",
    )
    add_zenoh_args(p)
    p.set_defaults(func=run)


def publish_sim(
    session: Any,
    stop: StopFlag,
    *,
    scenario: str = "translate5",
    agent: str = "robot1",
    rate: float | None = 100.0,
    steps: int | None = None,
    seed: int = 0,
    batch: int = 1,
    encoding: str = "protobuf",
    truth: bool = True,
    wait_subscriber: float = 10.0,
    overrides: dict[str, Any] | None = None,
    linger: float = 10.0,
    report: dict[str, Any] | None = None,
) -> int:
    """Publish until ``steps`` samples or ``stop``; returns the number published.

    Pacing uses an absolute schedule (no drift from sleep overshoot). At the end an
    end-of-stream marker ``{"last_seq": N}`` goes to ``hsmc/<agent>/end`` (a learner counts
    a tail that never arrived) and, while a subscriber is matched, the publisher waits up
    to ``linger`` seconds for a learner's model to acknowledge seq N (``report``, if given,
    receives ``acknowledged``).
    """
    import zenoh

    from .. import wire
    from ..sim.worlds import make_world
    from ..types import SampleBatch, TruthBatch

    world = make_world(scenario, seed, **(overrides or {}))
    kind = world.motor_kind  # declared on every message: the learner models it so
    enc = wire.SAMPLES_PROTOBUF if encoding == "protobuf" else wire.JSON_ENCODING
    tenc = wire.TRUTH_PROTOBUF if encoding == "protobuf" else wire.JSON_ENCODING
    block = zenoh.CongestionControl.BLOCK
    pub = session.declare_publisher(f"hsmc/{agent}/samples", encoding=enc, congestion_control=block)
    tpub = session.declare_publisher(f"hsmc/{agent}/truth", encoding=tenc, congestion_control=block)
    endpub = session.declare_publisher(
        f"hsmc/{agent}/end", encoding=wire.JSON_ENCODING, congestion_control=block
    )
    token = session.liveliness().declare_token(f"hsmc/{agent}/alive/sim")
    sent = 0
    last_seq = -1
    try:
        deadline = time.monotonic() + wait_subscriber
        while (
            not pub.matching_status.matching
            and time.monotonic() < deadline
            and not stop.is_set()
        ):
            time.sleep(0.01)
        if not pub.matching_status.matching:
            log.warning("no subscriber on hsmc/%s/samples after %.1f s; publishing anyway "
                        "(samples nobody receives are lost)", agent, wait_subscriber)
        t0 = time.monotonic()
        while not stop.is_set() and (steps is None or sent < steps):
            n = batch if steps is None else min(batch, steps - sent)
            c = world.step(n)
            pub.put(wire.encode_samples(SampleBatch(c.seq, c.t, c.motor, c.sensor, kind,
                                                    world.change_channels), enc))
            if truth:
                tpub.put(wire.encode_truth(TruthBatch(c.seq, c.config, c.d, c.phi), tenc))
            sent += n
            last_seq = int(c.seq[-1])
            if rate:
                delay = t0 + sent / rate - time.monotonic()
                if delay > 0:
                    stop.wait(delay)
        if last_seq >= 0:
            endpub.put(json.dumps({"last_seq": last_seq, "published": sent}))
            acked = _await_ack(session, agent, last_seq, linger, pub)
            if report is not None:
                report["acknowledged"] = acked
    finally:
        time.sleep(0.3)  # zenoh has no flush: let queued messages leave before closing
        token.undeclare()
        pub.undeclare()
        tpub.undeclare()
        endpub.undeclare()
    return sent


def _await_ack(session: Any, agent: str, last_seq: int, linger: float, pub: Any) -> bool | None:
    """Poll ``hsmc/<agent>/model`` until a learner reports ``last_seq`` (True), or give up
    after ``linger`` seconds (False, with a warning); None when nobody subscribes."""
    if linger <= 0 or not pub.matching_status.matching:
        return None
    deadline = time.monotonic() + linger
    seen = None
    while time.monotonic() < deadline:
        for reply in session.get(f"hsmc/{agent}/model", timeout=1.0):
            try:
                seen = json.loads(reply.ok.payload.to_string()).get("last_seq")
            except Exception:  # an error reply or a foreign answer: keep waiting
                continue
            if isinstance(seen, int) and seen >= last_seq:
                return True
        time.sleep(0.05)
    log.warning("no learner acknowledged seq %d within %.1f s (last acknowledged: %s); the "
                "tail may be lost -- the learner counts it from the end marker", last_seq,
                linger, seen)
    return False


def run(args: argparse.Namespace) -> int:
    from ..sim.wall import parse_phases, preset
    from ..sim.worlds import is_wall, make_world

    stop = StopFlag().install()
    if not is_wall(args.scenario) and (args.phases or args.sigma_m is not None):
        print(f"hsmc sim: --phases and --sigma-m are wall-world options; {args.scenario!r} "
              "is not a wall preset", file=sys.stderr)
        return 2
    try:
        if args.phases:
            preset(args.scenario, phases=parse_phases(args.phases))
    except ValueError as exc:
        print(f"hsmc sim: --phases: {exc}", file=sys.stderr)
        return 2
    try:
        make_world(args.scenario, args.seed)  # fail now (e.g. no gymnasium), not mid-run
    except ImportError as exc:
        print(f"hsmc sim: {exc}", file=sys.stderr)
        return 2
    try:
        session = open_session(args)
    except ConfigError as exc:
        print(f"hsmc sim: {exc}", file=sys.stderr)
        return 2
    try:
        t0 = time.monotonic()
        overrides = {"sigma_m": args.sigma_m} if args.sigma_m is not None else {}
        if args.phases:
            overrides["phases"] = parse_phases(args.phases)
        extra: dict[str, Any] = {}
        sent = publish_sim(
            session,
            stop,
            scenario=args.scenario,
            agent=args.agent,
            rate=None if args.max_rate else args.rate,
            steps=args.steps,
            seed=args.seed,
            batch=max(1, args.batch),
            encoding=args.encoding,
            truth=not args.no_truth,
            wait_subscriber=args.wait_subscriber,
            overrides=overrides,
            linger=args.linger,
            report=extra,
        )
        dt = time.monotonic() - t0
        log.info("published %d samples on hsmc/%s/samples in %.2f s", sent, args.agent, dt)
        print(json.dumps({"agent": args.agent, "published": sent, "seconds": round(dt, 3),
                          **extra}))
    finally:
        session.close()
    return 0
