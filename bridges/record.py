"""``hsmc record``: zenoh -> MCAP for any key expression, keeping payloads and encodings.

Like ``ros2 bag record``: every sample becomes one MCAP message on the channel of its key
(topic ``/<key>``, zenoh key and encoding in the channel metadata), so ``hsmc replay`` is
its exact inverse. With one key expression (the default ``hsmc/**``) the file keeps the
arrival order across keys; several ``-k`` are polled in turn, so their relative order is
only approximate. Samples are taken from a FIFO channel subscriber (never a callback: the
writer may block on disk, and callback subscribers hang the interpreter if left open).
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
import time
from typing import Any

from hsmc.service.zconfig import StopFlag, add_zenoh_args, make_config

from . import run_in_session

__all__ = ["register", "run", "record"]

log = logging.getLogger("hsmc.record")


def record(
    session: Any,
    keys: list[str],
    output: str,
    *,
    max_duration: float | None = None,
    max_messages: int | None = None,
    stop: StopFlag | threading.Event | None = None,
    metadata: dict[str, Any] | None = None,
) -> int:
    """Record ``keys`` from an open zenoh session into ``output``; returns messages written.
    Stops at ``max_duration`` seconds, ``max_messages`` messages, or when ``stop`` is set."""
    from hsmc import __version__
    from hsmc.mcap.channels import RECORD_METADATA
    from hsmc.mcap.writer import McapWriter

    stop = stop or StopFlag()
    writer = McapWriter(output)
    subs = []
    n = 0
    try:
        writer.add_metadata(
            RECORD_METADATA, {"hsmc_version": __version__, "keys": keys, **(metadata or {})}
        )
        subs = [session.declare_subscriber(k) for k in keys]
        log.info("recording %s -> %s", ", ".join(keys), output)
        deadline = None if max_duration is None else time.monotonic() + max_duration
        progress = _Progress()
        while not stop.is_set():
            progress.tick(n)
            if deadline is not None and time.monotonic() >= deadline:
                break
            got = False
            for sub in subs:
                sample = sub.try_recv()
                while sample is not None:
                    got = True
                    progress.key(str(sample.key_expr))
                    writer.write(
                        str(sample.key_expr),
                        sample.payload.to_bytes(),
                        str(sample.encoding),
                        time.time_ns(),
                    )
                    n += 1
                    if max_messages is not None and n >= max_messages:
                        stop.set()
                        break
                    sample = sub.try_recv()
            if not got:
                time.sleep(0.0005)
    finally:
        for sub in subs:
            sub.undeclare()
        writer.finish()
    return n


class _Progress:
    """Progress on stderr, as ros2 bag does: one line per topic when it first appears,
    and the message count every ``every`` seconds (on a terminal, one line rewritten)."""

    def __init__(self, every: float = 5.0) -> None:
        self.every, self.seen = every, set()
        self.next = time.monotonic() + every
        self.tty = sys.stderr.isatty()

    def key(self, key: str) -> None:
        if key not in self.seen:
            self.seen.add(key)
            print(f"{chr(13) if self.tty else ''}hsmc record: new topic /{key}",
                  file=sys.stderr, flush=True)

    def tick(self, n: int) -> None:
        now = time.monotonic()
        if now < self.next:
            return
        self.next = now + self.every
        line = f"hsmc record: {n} messages on {len(self.seen)} topics"
        print(f"\r{line}" if self.tty else line, end="" if self.tty else "\n",
              file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    """The ``hsmc record`` command."""
    import zenoh

    try:
        conf = make_config(args)
    except (ValueError, OSError, zenoh.ZError) as exc:
        print(f"hsmc record: bad zenoh configuration: {exc}", file=sys.stderr)
        return 2

    def work(session: Any, stop: StopFlag) -> str:
        n = record(session, args.key or ["hsmc/**"], args.output,
                   max_duration=args.max_duration, max_messages=args.max_messages, stop=stop)
        return f"recorded {n} messages into {args.output}"

    return run_in_session("record", conf, work, (OSError,))


def register(subparsers: Any) -> None:
    """Add ``hsmc record``."""
    p = subparsers.add_parser(
        "record", help="record zenoh traffic into an MCAP file",
        description="Record zenoh samples into MCAP, one channel per key, payloads and "
        "encodings kept, so 'hsmc replay' is the exact inverse. Prints each topic as it "
        "appears and the message count every 5 s; Ctrl-C stops and finishes the file.")
    p.add_argument("-k", "--key", action="append", metavar="KEYEXPR",
                   help="key expression to record (repeatable; default hsmc/**)")
    p.add_argument("-o", "--output", required=True, metavar="FILE.mcap",
                   help="the MCAP file to write (replaced if it exists)")
    p.add_argument("--max-duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--max-messages", type=int, metavar="N", help="stop after N messages")
    add_zenoh_args(p)
    p.set_defaults(func=run)
