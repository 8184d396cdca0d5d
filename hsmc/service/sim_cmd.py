"""``hsmc sim``: the bundled wall-world simulator as a zenoh publisher of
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
    from ..sim.wall import PRESETS

    p = subparsers.add_parser(
        "sim",
        help="the simulator publisher",
        description="Publish wall-world samples on hsmc/<agent>/samples (BLOCK congestion "
        "control: nothing is silently dropped) and the truth on hsmc/<agent>/truth.",
    )
    p.add_argument("--scenario", default="translate5", choices=sorted(PRESETS))
    p.add_argument("--agent", default="robot1", metavar="ID")
    rate = p.add_mutually_exclusive_group()
    rate.add_argument(
        "--rate", type=float, default=100.0, metavar="HZ", help="samples per second (default 100)"
    )
    rate.add_argument("--max-rate", action="store_true", help="publish as fast as possible")
    p.add_argument("--steps", type=int, metavar="N", help="stop after N samples (default: run)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--batch", type=int, default=1, metavar="B", help="samples per message")
    p.add_argument("--encoding", choices=["protobuf", "json"], default="protobuf")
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
) -> int:
    """Publish until ``steps`` samples or ``stop``; returns the number published.

    Pacing uses an absolute schedule (no drift from sleep overshoot).
    """
    import zenoh

    from .. import wire
    from ..sim.wall import WallWorld, preset
    from ..types import SampleBatch, TruthBatch

    world = WallWorld(preset(scenario, **(overrides or {})), seed=seed)
    enc = wire.SAMPLES_PROTOBUF if encoding == "protobuf" else wire.JSON_ENCODING
    tenc = wire.TRUTH_PROTOBUF if encoding == "protobuf" else wire.JSON_ENCODING
    block = zenoh.CongestionControl.BLOCK
    pub = session.declare_publisher(f"hsmc/{agent}/samples", encoding=enc, congestion_control=block)
    tpub = session.declare_publisher(f"hsmc/{agent}/truth", encoding=tenc, congestion_control=block)
    token = session.liveliness().declare_token(f"hsmc/{agent}/alive/sim")
    sent = 0
    try:
        deadline = time.monotonic() + wait_subscriber
        while not pub.matching_status and time.monotonic() < deadline and not stop.is_set():
            time.sleep(0.01)
        if not pub.matching_status:
            log.warning("no subscriber on hsmc/%s/samples yet; publishing anyway", agent)
        t0 = time.monotonic()
        while not stop.is_set() and (steps is None or sent < steps):
            n = batch if steps is None else min(batch, steps - sent)
            c = world.step(n)
            pub.put(wire.encode_samples(SampleBatch(c.seq, c.t, c.motor, c.sensor), enc))
            if truth:
                tpub.put(wire.encode_truth(TruthBatch(c.seq, c.config, c.d, c.phi), tenc))
            sent += n
            if rate:
                delay = t0 + sent / rate - time.monotonic()
                if delay > 0:
                    stop.wait(delay)
    finally:
        time.sleep(0.3)  # zenoh has no flush: let queued messages leave before closing
        token.undeclare()
        pub.undeclare()
        tpub.undeclare()
    return sent


def run(args: argparse.Namespace) -> int:
    from ..sim.wall import parse_phases, preset

    stop = StopFlag().install()
    try:
        if args.phases:
            preset(args.scenario, phases=parse_phases(args.phases))
    except ValueError as exc:
        print(f"hsmc sim: --phases: {exc}", file=sys.stderr)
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
        )
        dt = time.monotonic() - t0
        log.info("published %d samples on hsmc/%s/samples in %.2f s", sent, args.agent, dt)
        print(json.dumps({"agent": args.agent, "published": sent, "seconds": round(dt, 3)}))
    finally:
        session.close()
    return 0
