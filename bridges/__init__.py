"""Bridges between zenoh and MCAP files: ``hsmc record`` (zenoh -> MCAP) and ``hsmc replay``
(MCAP -> zenoh), installed as ``hsmc.bridges``. Both take zenoh's example flags
(``-m/-e/-l/-c/--no-multicast-scouting/--cfg``) from ``hsmc.service.zconfig``; zenoh itself
is imported when a command runs."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

from hsmc.service.zconfig import StopFlag

__all__ = ["stop_on_signals", "open_session", "run_in_session"]


def stop_on_signals() -> StopFlag:
    """A stop flag set by SIGINT or SIGTERM (the bridges finish their file, then exit). The
    service's own, whose handler takes no lock: an ``Event.set()`` handler could deadlock
    against the main thread's own ``wait`` (see ``StopFlag``)."""
    return StopFlag().install()


def open_session(command: str, conf: Any) -> Any | None:
    """A zenoh session, or None after a one-line error on stderr."""
    import zenoh

    try:
        return zenoh.open(conf)
    except zenoh.ZError as exc:
        print(f"hsmc {command}: cannot open zenoh session: {exc}", file=sys.stderr)
        return None


def run_in_session(command: str, conf: Any, work: Callable[[Any, StopFlag], str],
                   errors: tuple[type[BaseException], ...]) -> int:
    """The body of a bridge command: open the session, run ``work(session, stop)`` (stop is
    set by SIGINT/SIGTERM) and print the line it returns; ``errors`` become one line on
    stderr and exit 1. The session is closed on every path."""
    stop = stop_on_signals()
    session = open_session(command, conf)
    if session is None:
        return 1
    try:
        done = work(session, stop)
    except errors as exc:
        print(f"hsmc {command}: {exc}", file=sys.stderr)
        return 1
    finally:
        session.close()
    print(done, file=sys.stderr)
    return 0
