"""Helpers for the service tests (no tests here): hsmc commands as separate processes on
loopback zenoh with per-test ports, and an in-test zenoh observer. Every wait has a timeout
and every process is killed in ``finally`` so a failure never hangs the suite."""

from __future__ import annotations

import contextlib
import json
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from typing import Any

import numpy as np

ENV = {**os.environ, "RERUN_ANALYTICS": "0", "PYTHONUNBUFFERED": "1"}
ZFLAGS = ["--no-multicast-scouting"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_port(port: int, timeout: float = 20.0) -> None:
    """Wait until something listens on 127.0.0.1:port (a router that is starting)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with socket.socket() as s:
            s.settimeout(0.5)
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    raise AssertionError(f"nothing listens on port {port} after {timeout} s")


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


def hsmc(*args: str) -> subprocess.Popen[str]:
    """Start ``python -m hsmc ARGS`` with stdout captured (the JSON report)."""
    return subprocess.Popen(
        [sys.executable, "-m", "hsmc", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )


def finish(proc: subprocess.Popen[str], timeout: float = 30.0) -> tuple[int, str, str]:
    """Wait for a process (killing it on timeout) and return (rc, stdout, stderr)."""
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate(timeout=10)
        raise AssertionError(f"process timed out: {proc.args}\n{err[-3000:]}") from None
    return proc.returncode, out, err


def report(proc: subprocess.Popen[str], timeout: float = 30.0) -> dict[str, Any]:
    rc, out, err = finish(proc, timeout)
    assert rc == 0, f"rc={rc}\n{err[-3000:]}"
    return json.loads(out.strip().splitlines()[-1])


@contextlib.contextmanager
def processes() -> Iterator[list[subprocess.Popen[str]]]:
    """A list to register processes in; all still running are killed on exit."""
    procs: list[subprocess.Popen[str]] = []
    try:
        yield procs
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                with contextlib.suppress(Exception):
                    p.communicate(timeout=10)


def zsession(connect: str, mode: str = "peer") -> Any:
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([connect]))
    return zenoh.open(conf)


def wait_alive(session: Any, key: str, count: int = 1, timeout: float = 20.0) -> list[str]:
    """Wait until ``count`` liveliness tokens match ``key``; returns their keys."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        keys = [
            str(r.ok.key_expr)
            for r in session.liveliness().get(key, timeout=1.0)
            if r.ok is not None
        ]
        if len(keys) >= count:
            time.sleep(0.3)  # let subscriber declarations propagate too
            return keys
        time.sleep(0.1)
    raise AssertionError(f"no liveliness token {key!r} within {timeout} s")


def collect(sub: Any, done: Any, timeout: float = 30.0, settle: float = 0.5) -> list[Any]:
    """Drain a channel subscriber until ``done(samples)`` or timeout (+ a short settle)."""
    got: list[Any] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not done(got):
        s = sub.try_recv()
        if s is None:
            time.sleep(0.005)
            continue
        got.append((str(s.key_expr), s.payload.to_bytes(), str(s.encoding)))
    end = time.monotonic() + settle
    while time.monotonic() < end:
        s = sub.try_recv()
        if s is None:
            time.sleep(0.01)
            continue
        got.append((str(s.key_expr), s.payload.to_bytes(), str(s.encoding)))
    return got


def estimates_by_seq(msgs: list[tuple[str, bytes, str]]) -> dict[int, dict[str, Any]]:
    """{seq: {state, contexts, posterior (as {id: p}), surprise}} from estimate messages."""
    from hsmc import wire

    out: dict[int, dict[str, Any]] = {}
    for _key, payload, enc in msgs:
        e = wire.decode_estimates(payload, enc)
        for i, s in enumerate(e["seq"].tolist()):
            assert s not in out, f"seq {s} estimated twice"
            post = {
                int(c): float(p)
                for c, p in zip(e["context_ids"], e["posterior"][i], strict=True)
                if p
            }
            out[s] = {
                "state": int(e["state"][i]),
                "contexts": e["contexts"][i].tolist(),
                "posterior": post,
                "surprise": None if np.isnan(e["surprise"][i]) else float(e["surprise"][i]),
            }
    return out


def offline_estimates(scenario: str, seed: int, steps: int, batch: int) -> Any:
    """The same stream learned in-process (same batching): the reference for live runs."""
    from hsmc import Learner
    from hsmc.sim.wall import WallWorld, preset

    c = WallWorld(preset(scenario), seed=seed).step(steps)
    learner = Learner()
    parts = [
        learner.learn_many(c.motor[i : i + batch], c.sensor[i : i + batch])
        for i in range(0, steps, batch)
    ]
    return c, np.concatenate([p.contexts for p in parts]), np.concatenate([p.states for p in parts])


def offline_by_seq(scenario: str, seed: int, steps: int, batch: int) -> dict[int, dict[str, Any]]:
    """Like ``estimates_by_seq`` for the in-process run of the same stream and batching."""
    from hsmc import Learner, wire
    from hsmc.sim.wall import WallWorld, preset
    from hsmc.types import SampleBatch

    c = WallWorld(preset(scenario), seed=seed).step(steps)
    learner = Learner()
    msgs = []
    for i in range(0, steps, batch):
        b = SampleBatch(
            c.seq[i : i + batch],
            c.t[i : i + batch],
            c.motor[i : i + batch],
            c.sensor[i : i + batch],
        )
        est = learner.learn_many(b.motor, b.sensor)
        msgs.append(
            ("", wire.encode_estimates(b, est, wire.ESTIMATES_PROTOBUF), wire.ESTIMATES_PROTOBUF)
        )
    return estimates_by_seq(msgs)
