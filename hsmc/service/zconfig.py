"""zenoh session options shared by every service command, spelled like zenoh's own example
programs (``-m``, ``-e``, ``-l``, ``-c``, ``--no-multicast-scouting``, ``--cfg KEY:VALUE``) so
that a zenoh user needs nothing new. ``ZENOH_CONFIG`` is honoured when ``-c`` is not given.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import threading
import time
from typing import Any

__all__ = ["add_zenoh_args", "make_config", "open_session", "StopFlag", "ConfigError"]

log = logging.getLogger(__name__)


class ConfigError(ValueError):
    """A zenoh option the library refused (reported as a one-line error, exit 2)."""


def add_zenoh_args(parser: argparse.ArgumentParser, default_mode: str = "peer") -> None:
    """Add zenoh's standard session flags to ``parser``."""
    g = parser.add_argument_group("zenoh session")
    g.add_argument(
        "-m",
        "--mode",
        choices=["peer", "client", "router"],
        default=None,
        help=f"zenoh session mode (default {default_mode}, or the config file's)",
    )
    g.add_argument(
        "-e",
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="endpoint to connect to, e.g. tcp/192.168.1.10:7447 (repeatable)",
    )
    g.add_argument(
        "-l",
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable)",
    )
    g.add_argument("-c", "--config", metavar="FILE", help="zenoh config file (JSON5)")
    g.add_argument(
        "--no-multicast-scouting", action="store_true", help="disable multicast scouting"
    )
    g.add_argument(
        "--cfg",
        action="append",
        default=[],
        metavar="KEY:VALUE",
        help="any zenoh config entry, VALUE in JSON5, e.g. --cfg 'timestamping/enabled:true'",
    )
    parser.set_defaults(_zenoh_default_mode=default_mode)


def make_config(args: argparse.Namespace) -> Any:
    """A ``zenoh.Config`` from the parsed flags (file or ``ZENOH_CONFIG`` first, flags on top)."""
    import zenoh

    try:
        if args.config:
            conf = zenoh.Config.from_file(args.config)
        elif os.environ.get(zenoh.Config.DEFAULT_CONFIG_PATH_ENV):
            conf = zenoh.Config.from_env()
        else:
            conf = zenoh.Config()
            conf.insert_json5("mode", json.dumps(args._zenoh_default_mode))
        if args.mode:
            conf.insert_json5("mode", json.dumps(args.mode))
        for ep in (args.connect or []) + (args.listen or []):
            _check_endpoint(ep)
        if args.connect:
            conf.insert_json5("connect/endpoints", json.dumps(args.connect))
        if args.listen:
            conf.insert_json5("listen/endpoints", json.dumps(args.listen))
        if args.no_multicast_scouting:
            conf.insert_json5("scouting/multicast/enabled", "false")
        for item in args.cfg:
            key, sep, value = item.partition(":")
            if not sep:
                raise ConfigError(f"--cfg {item!r}: expected KEY:VALUE")
            conf.insert_json5(key, value)
    except zenoh.ZError as exc:
        raise ConfigError(f"zenoh config: {exc}".split(" at /")[0]) from None
    return conf


_PORTED = ("tcp", "udp", "tls", "quic", "ws")


def _check_endpoint(ep: str) -> None:
    """An IP endpoint needs a port: ``tcp/127.0.0.1`` would be accepted by zenoh and then
    never connect."""
    proto, sep, rest = str(ep).partition("/")
    if not sep or not rest:
        raise ConfigError(f"endpoint {ep!r}: expected PROTOCOL/ADDRESS, e.g. tcp/127.0.0.1:7447")
    addr = rest.split("#")[0].split("?")[0]
    if proto in _PORTED:
        host, colon, port = addr.rpartition(":")
        if not colon or not host or not port.isdigit() or not 0 <= int(port) < 65536:
            raise ConfigError(
                f"endpoint {ep!r}: no valid port (write e.g. {proto}/{addr or '127.0.0.1'}:7447)"
            )


def open_session(args: argparse.Namespace) -> Any:
    """Open a zenoh session from the parsed flags."""
    import zenoh

    conf = make_config(args)
    try:
        return zenoh.open(conf)
    except zenoh.ZError as exc:
        raise ConfigError(f"cannot open zenoh session: {exc}".split(" at /")[0]) from None


class StopFlag:
    """A stop request set by SIGINT/SIGTERM (or by code), waited on by the main loop.

    Signals only set a flag: the actual shutdown (finish the batch, flush, checkpoint, close
    zenoh) runs in normal code, so it never happens inside a signal handler.

    The handler takes no lock. Python runs it in the main thread between two bytecodes,
    possibly while that thread is inside ``wait`` and holds the event's own lock, a plain
    ``Lock``: ``Event.set()`` there blocks on it forever (CPython issue 126434 is the same
    trap in multiprocessing). So a signal writes a plain attribute, and ``wait`` looks at it
    every ``POLL`` seconds: a signal ends a wait within that time.
    """

    POLL = 0.05

    def __init__(self) -> None:
        self.event = threading.Event()
        self.signal: int | None = None

    def install(self) -> StopFlag:
        """Route SIGINT/SIGTERM here (main thread only; a no-op elsewhere)."""
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, self._handler)
        return self

    def _handler(self, signum: int, _frame: object) -> None:
        if self.is_set():  # a second signal: the user insists, stop the hard way
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            raise KeyboardInterrupt
        self.signal = signum  # an attribute, not event.set(): see the class docstring

    def set(self) -> None:
        self.event.set()

    def is_set(self) -> bool:
        return self.signal is not None or self.event.is_set()

    def wait(self, timeout: float | None = None) -> bool:
        """True once stopped, False after ``timeout`` seconds without a stop."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self.is_set():
            left = self.POLL if deadline is None else min(self.POLL, deadline - time.monotonic())
            if left <= 0:
                return False
            self.event.wait(left)
        return True
