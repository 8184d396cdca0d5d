"""Fixtures of the service tests: ``hsmc sim`` and ``hsmc learn`` started on a loopback
endpoint, waiting for liveliness tokens and listening ports, draining a subscriber, and
estimates by seq -- received, or computed in-process for the same stream and batching
(the reference every live run must equal)."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

ZFLAGS = ["--no-multicast-scouting"]


@pytest.fixture
def start_sim(procs: Any) -> Callable[..., Any]:
    """``start_sim(connect, agent, steps, *flags, batch=100, seed=0)``: ``hsmc sim`` at
    maximum rate unless ``flags`` say otherwise (``--rate``, ``-m client``...)."""

    def start(connect: str, agent: str, steps: int, *flags: str, batch: int = 100,
              seed: int = 0) -> Any:
        rate = [] if any(f.startswith("--rate") for f in flags) else ["--max-rate"]
        return procs.start("sim", "-e", connect, *ZFLAGS, "--agent", agent, "--steps",
                           str(steps), "--batch", str(batch), "--seed", str(seed), *rate,
                           *flags)

    return start


@pytest.fixture
def start_learn(procs: Any) -> Callable[..., Any]:
    """``start_learn(listen, *flags)``: ``hsmc learn`` listening on ``listen`` (or, with
    ``listen=None``, configured by ``flags`` alone)."""

    def start(listen: str | None, *flags: str) -> Any:
        where = ["-l", listen] if listen else []
        return procs.start("learn", *where, *ZFLAGS, *flags)

    return start


def _wait_port(port: int, timeout: float = 20.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with socket.socket() as s:
            s.settimeout(0.5)
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    raise AssertionError(f"nothing listens on port {port} after {timeout} s")


@pytest.fixture(scope="session")
def wait_port() -> Callable[..., None]:
    """``wait_port(port)``: until something listens on 127.0.0.1:port (a router starting)."""
    return _wait_port


def _wait_alive(session: Any, key: str, count: int = 1, timeout: float = 20.0) -> list[str]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        keys = [str(r.ok.key_expr) for r in session.liveliness().get(key, timeout=1.0)
                if r.ok is not None]
        if len(keys) >= count:
            time.sleep(0.3)  # let subscriber declarations propagate too
            return keys
        time.sleep(0.1)
    raise AssertionError(f"no liveliness token {key!r} within {timeout} s")


@pytest.fixture(scope="session")
def wait_alive() -> Callable[..., list[str]]:
    """``wait_alive(session, key, count=1)``: until ``count`` liveliness tokens match."""
    return _wait_alive


def _collect(sub: Any, done: Any, timeout: float = 30.0, settle: float = 0.5) -> list[Any]:
    got: list[Any] = []
    deadline = time.monotonic() + timeout
    end = None
    while True:
        now = time.monotonic()
        if end is None and (now >= deadline or done(got)):
            end = now + settle
        if end is not None and now >= end:
            return got
        s = sub.try_recv()
        if s is None:
            time.sleep(0.005 if end is None else 0.01)
            continue
        got.append((str(s.key_expr), s.payload.to_bytes(), str(s.encoding)))


@pytest.fixture(scope="session")
def collect() -> Callable[..., list[Any]]:
    """``collect(sub, done, timeout=30, settle=0.5)``: (key, payload, encoding) from a
    channel subscriber until ``done(received)`` or the timeout, then a short settle."""
    return _collect


def _estimates_by_seq(msgs: list[tuple[str, bytes, str]]) -> dict[int, dict[str, Any]]:
    from hsmc import wire

    out: dict[int, dict[str, Any]] = {}
    for _key, payload, enc in msgs:
        e = wire.decode_estimates(payload, enc)
        for i, s in enumerate(e["seq"].tolist()):
            assert s not in out, f"seq {s} estimated twice"
            post = {int(c): float(p) for c, p in zip(e["context_ids"], e["posterior"][i],
                                                     strict=True) if p}
            out[s] = {
                "state": int(e["state"][i]),
                "contexts": e["contexts"][i].tolist(),
                "posterior": post,
                "surprise": None if np.isnan(e["surprise"][i]) else float(e["surprise"][i]),
            }
    return out


@pytest.fixture(scope="session")
def estimates_by_seq() -> Callable[..., dict[int, dict[str, Any]]]:
    """``estimates_by_seq(msgs)``: {seq: state, contexts, posterior {id: p}, surprise}."""
    return _estimates_by_seq


def _offline(scenario: str, seed: int, steps: int, batch: int) -> tuple[Any, list[Any]]:
    """The stream the simulator publishes, learned in-process with the same batching."""
    from hsmc import Learner
    from hsmc.sim import WallWorld, preset

    c = WallWorld(preset(scenario), seed=seed).step(steps)
    learner = Learner()
    return c, [(i, learner.learn_many(c.motor[i:i + batch], c.sensor[i:i + batch]))
               for i in range(0, steps, batch)]


@pytest.fixture(scope="session")
def offline_by_seq() -> Callable[..., dict[int, dict[str, Any]]]:
    """``offline_by_seq(scenario, seed, steps, batch)``: like ``estimates_by_seq`` for the
    in-process run of the same stream and batching."""
    from hsmc import wire
    from hsmc.types import SampleBatch

    def by_seq(scenario: str, seed: int, steps: int, batch: int) -> dict[int, dict[str, Any]]:
        c, parts = _offline(scenario, seed, steps, batch)
        enc = wire.ESTIMATES_PROTOBUF
        msgs = []
        for i, est in parts:
            b = SampleBatch(c.seq[i:i + batch], c.t[i:i + batch], c.motor[i:i + batch],
                            c.sensor[i:i + batch])
            msgs.append(("", wire.encode_estimates(b, est, enc), enc))
        return _estimates_by_seq(msgs)

    return by_seq
