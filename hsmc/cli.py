"""The ``hsmc`` command line: it only parses arguments and hands over to the module that
owns each command. Command modules are imported lazily so ``hsmc eval`` never loads zenoh.

Each command module exposes ``register(subparsers)`` which adds its parser and sets
``func`` (called with the parsed namespace, returns an exit code).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

# command name -> module exposing register(subparsers)
COMMANDS: dict[str, str] = {
    "eval": "hsmc.evaluation.evaluate",
    "sim": "hsmc.service.sim_cmd",
    "learn": "hsmc.service.learn_cmd",
    "router": "hsmc.service.router_cmd",
    "demo": "hsmc.service.demo_cmd",
    "record": "hsmc.bridges.record",
    "replay": "hsmc.bridges.replay",
    "score": "hsmc.mcap.score",
    "mcap": "hsmc.mcap.info",
    "plot": "hsmc.plots.views",
}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hsmc", description="Hierarchical online learner of sensorimotor contingencies."
    )
    from . import __version__

    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging")
    parser.add_argument("--version", action="version", version=f"hsmc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module in COMMANDS.items():
        if only is not None and name != only:
            sub.add_parser(name, help=f"(see hsmc {name} --help)", add_help=False)
            continue
        importlib.import_module(module).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    cmd = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(cmd if cmd in COMMANDS else None)
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.WARNING - 10 * min(args.verbose, 2) if args.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # `hsmc eval ... | head`: the reader left; not an error of ours
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # no second error when Python flushes stdout
        return 141
