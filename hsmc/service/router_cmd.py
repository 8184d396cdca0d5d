"""``hsmc router``: a zenoh router (a Python session in router mode) for multi-machine use --
one per site; robots, simulators and learners connect to it as peers or clients."""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from typing import Any

from .zconfig import ConfigError, StopFlag, add_zenoh_args, open_session

__all__ = ["register", "run"]

log = logging.getLogger("hsmc.router")


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "router",
        help="a zenoh router for multi-machine deployments",
        description="Run a zenoh router until SIGINT/SIGTERM. TLS, authentication and access "
        "control come from a zenoh config file (-c FILE.json5).",
    )
    p.add_argument("--max-duration", type=float, metavar="S", help="stop after S seconds")
    add_zenoh_args(p, default_mode="router")
    p.set_defaults(func=run)


def _listening(args: argparse.Namespace) -> str:
    """The endpoints the router listens on, from the flags or else from its config file."""
    if args.listen:
        return ", ".join(args.listen)
    try:
        from .zconfig import make_config

        eps = json.loads(make_config(args).get_json("listen/endpoints"))
        if isinstance(eps, dict):  # per-mode form: {"router": [...], ...}
            eps = eps.get("router", [])
        return ", ".join(map(str, eps)) or "zenoh's default endpoints"
    except Exception:  # only a log line: never fail the router for it
        return "the config file's endpoints"


def run(args: argparse.Namespace) -> int:
    stop = StopFlag().install()
    from_file = bool(args.config or os.environ.get("ZENOH_CONFIG"))
    if not args.listen and not from_file and not args.cfg:
        args.listen = ["tcp/0.0.0.0:7447"]
    if args.mode is None and not from_file:
        args.mode = "router"
    try:
        session = open_session(args)
    except ConfigError as exc:
        print(f"hsmc router: {exc}", file=sys.stderr)
        return 2
    try:
        log.info("zenoh router %s listening on %s", session.zid(), _listening(args))
        t0 = time.monotonic()
        while not stop.wait(0.2):
            if args.max_duration is not None and time.monotonic() - t0 >= args.max_duration:
                break
    finally:
        session.close()
    return 0
