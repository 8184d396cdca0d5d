"""A private zenoh network on this machine: free TCP ports on 127.0.0.1 and sessions with
multicast scouting off, so nothing outside the process group joins (``hsmc demo``, the
benchmarks and the tests)."""

from __future__ import annotations

import json
import socket
from typing import Any

__all__ = ["free_port", "endpoint", "session"]


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


def session(listen: str | None = None, connect: str | None = None, mode: str = "peer") -> Any:
    """A zenoh session listening on and/or connecting to loopback endpoints."""
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps([listen]))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps([connect]))
    return zenoh.open(conf)
