"""``hsmc replay``: MCAP -> zenoh, with the recorded timing scaled by ``--rate``.

Like ``ros2 bag play``. Each channel is published on the zenoh key and encoding stored in
its metadata (``hsmc record`` and the MCAP sink write them), with ``CongestionControl.BLOCK``
so a slow subscriber slows the replay down instead of silently losing messages.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
import time
from typing import Any

from hsmc.mcap.channels import channel_encoding, channel_key, is_derived
from hsmc.mcap.reader import McapFileError, iter_mcap, open_summary
from hsmc.service.zconfig import StopFlag, add_zenoh_args, make_config

from . import run_in_session

__all__ = ["register", "run", "replay", "parse_remap"]

log = logging.getLogger("hsmc.replay")


def parse_remap(items: list[str]) -> list[tuple[str, str]]:
    """``OLD:=NEW`` key-prefix rewrites (``hsmc/a:=hsmc/b`` maps ``hsmc/a/samples``)."""
    out = []
    for item in items:
        old, sep, new = item.partition(":=")
        if not sep or not old:
            raise ValueError(f"--remap expects OLD:=NEW, got {item!r}")
        out.append((old.strip("/"), new.strip("/")))
    return out


def _remap(key: str, rules: list[tuple[str, str]]) -> str:
    for old, new in rules:
        if key == old or key.startswith(old + "/"):
            return new + key[len(old):]
    return key


def check_plan(path: str, topics: list[str] | None, remap: list[tuple[str, str]],
               start_offset: float) -> None:
    """ValueError (saying what to do) for a replay that would publish nothing: a --remap
    rule that matches no key, or a --start-offset past the end of the recording."""
    total, start_ns, keys = _plan(path, topics)
    names = sorted({k for k, _ in keys})
    for old, new in remap:
        if not any(k == old or k.startswith(old + "/") for k in names):
            raise ValueError(f"--remap {old}:={new} matches no key of {path} (its keys: "
                             f"{', '.join(names[:8])}{' ...' if len(names) > 8 else ''})")
    f, reader = open_summary(path)
    with f:
        st = reader.get_summary().statistics
    if st is not None and total and start_offset > 0:
        length = (int(st.message_end_time) - int(st.message_start_time)) / 1e9
        if start_offset > length:
            raise ValueError(f"--start-offset {start_offset:g} s is past the end of {path} "
                             f"(it spans {length:.3f} s)")


def _plan(path: str, topics: list[str] | None) -> tuple[int, int, list[tuple[str, str]]]:
    """(message count, first log time, (key, encoding) pairs) of the selected channels."""
    f, reader = open_summary(path)
    with f:
        s = reader.get_summary()
        wanted = None if topics is None else {"/" + t.lstrip("/") for t in topics}
        counts = dict(s.statistics.channel_message_counts) if s.statistics else {}
        chans = [c for c in s.channels.values()
                 if (wanted is None or c.topic in wanted) and not is_derived(c)]
        start = int(s.statistics.message_start_time) if s.statistics else 0
        pairs = [(channel_key(c), channel_encoding(c, s.schemas.get(c.schema_id))) for c in chans]
        return sum(int(counts.get(c.id, 0)) for c in chans), start, pairs


def replay(
    session: Any,
    path: str,
    *,
    rate: float | None = 1.0,
    loop: bool = False,
    start_offset: float = 0.0,
    topics: list[str] | None = None,
    remap: list[tuple[str, str]] | None = None,
    wait: float = 2.0,
    stop: StopFlag | threading.Event | None = None,
    progress: bool = True,
) -> int:
    """Publish the file's messages on ``session``; ``rate=None`` means as fast as possible.
    Waits up to ``wait`` s for every key to have a subscriber. Returns messages published."""
    import zenoh

    stop = stop or StopFlag()
    remap = remap or []
    total, start_ns, keys = _plan(path, topics)
    if total == 0:
        log.warning("%s: no messages on the selected topics", path)
        return 0
    t_from = start_ns + int(start_offset * 1e9)
    pubs: dict[tuple[str, str], Any] = {}

    def publisher(key: str, enc: str) -> Any:
        p = pubs.get((key, enc))
        if p is None:
            p = pubs[(key, enc)] = session.declare_publisher(
                key, encoding=zenoh.Encoding(enc),
                congestion_control=zenoh.CongestionControl.BLOCK,
            )
        return p

    # declare one publisher per key first so matching can be awaited before the first put
    probes = [publisher(_remap(k, remap), e) for k, e in dict.fromkeys(keys)]
    deadline = time.monotonic() + wait
    while probes and time.monotonic() < deadline and not stop.is_set():
        if all(p.matching_status.matching for p in probes):
            break
        time.sleep(0.01)
    else:
        if probes and wait > 0:
            log.warning("not every key has a subscriber after %.1f s; replaying anyway", wait)
    sent = 0
    is_tty = sys.stderr.isatty()
    try:
        while True:
            wall0, t0, last_print = time.monotonic(), None, 0.0
            for i, (key, payload, enc, log_ns) in enumerate(
                iter_mcap(path, topics=topics, start_time=t_from)
            ):
                if stop.is_set():
                    return sent
                t0 = log_ns if t0 is None else t0
                if rate:
                    delay = wall0 + (log_ns - t0) / 1e9 / rate - time.monotonic()
                    if delay > 0 and stop.wait(delay):
                        return sent
                publisher(_remap(key, remap), enc).put(payload)
                sent += 1
                now = time.monotonic()
                if progress and now - last_print >= (0.25 if is_tty else 2.0):
                    last_print = now
                    pct = 100.0 * (i + 1) / total if total else 100.0
                    sim = (log_ns - start_ns) / 1e9
                    end = "\r" if is_tty else "\n"
                    print(f"replay {i + 1}/{total} ({pct:5.1f} %) t={sim:.2f} s", end=end,
                          file=sys.stderr, flush=True)
            if not loop or stop.is_set():
                break
        return sent
    finally:
        time.sleep(0.2)  # let the last BLOCK-ed puts leave the transmit queue
        for p in pubs.values():
            p.undeclare()
        if progress and is_tty:
            print(file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    """The ``hsmc replay`` command: damaged files give one line on stderr and exit 1."""
    import zenoh

    try:
        remap = parse_remap(args.remap or [])
        open_summary(args.file)[0].close()  # fail before touching the network
        check_plan(args.file, args.topics, remap, args.start_offset)
        conf = make_config(args)
    except McapFileError as exc:
        print(f"hsmc replay: {exc}", file=sys.stderr)
        return 1
    except (ValueError, OSError, zenoh.ZError) as exc:
        print(f"hsmc replay: {exc}", file=sys.stderr)
        return 2
    if args.rate is not None and args.rate <= 0:
        print("hsmc replay: --rate must be > 0", file=sys.stderr)
        return 2

    def work(session: Any, stop: StopFlag) -> str:
        n = replay(
            session, args.file, rate=None if args.max_rate else (args.rate or 1.0),
            loop=args.loop, start_offset=args.start_offset, topics=args.topics, remap=remap,
            wait=args.wait, stop=stop, progress=not args.quiet,
        )
        return f"replayed {n} messages from {args.file}"

    return run_in_session("replay", conf, work, (McapFileError,))


def register(subparsers: Any) -> None:
    """Add ``hsmc replay``."""
    p = subparsers.add_parser("replay", help="publish an MCAP recording back onto zenoh")
    p.add_argument("file", metavar="FILE.mcap")
    speed = p.add_mutually_exclusive_group()
    speed.add_argument("--rate", type=float, default=None, metavar="R",
                       help="time scale: 2 plays twice as fast (default 1)")
    speed.add_argument("--max-rate", action="store_true", help="ignore timing: as fast as possible")
    p.add_argument("--loop", action="store_true", help="start over at the end until interrupted")
    p.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                   help="skip the first S seconds of the recording")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics/keys")
    p.add_argument("--remap", action="append", metavar="OLD:=NEW",
                   help="rewrite a key prefix (repeatable)")
    p.add_argument("--wait", type=float, default=2.0, metavar="S",
                   help="wait up to S s for subscribers before publishing (default 2)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    add_zenoh_args(p)
    p.set_defaults(func=run)
