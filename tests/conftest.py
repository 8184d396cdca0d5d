"""Fixtures shared by every test folder: paths of the bundled recordings, ``hsmc`` commands
as subprocesses (run to completion, or started and always killed at the end), free
loopback endpoints and zenoh sessions (closed at the end), MCAP messages of a file.

Every wait has a timeout and every process is killed at teardown, so a failure never
hangs the suite. zenoh runs on tcp/127.0.0.1 with multicast scouting off."""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

os.environ.setdefault("RERUN_ANALYTICS", "0")

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "RERUN_ANALYTICS": "0", "PYTHONUNBUFFERED": "1"}


@pytest.fixture(scope="session")
def root() -> Path:
    """The repository."""
    return ROOT


@pytest.fixture(scope="session")
def fixtures() -> Path:
    """``recordings/fixtures``: 20 000 steps of each preset, samples and truth."""
    return ROOT / "recordings" / "fixtures"


@pytest.fixture(scope="session")
def rerun_bin() -> str:
    import shutil

    return shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))


def _run(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "hsmc", *args], cwd=ROOT, env=ENV,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="session")
def hsmc() -> Callable[..., subprocess.CompletedProcess[str]]:
    """``hsmc(*args, timeout=60)``: run ``python -m hsmc ARGS`` to completion, captured."""
    return _run


class Processes:
    """``hsmc`` commands started in the background; all still running are killed at the
    end of the test."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen[str]] = []

    def start(self, *args: str) -> subprocess.Popen[str]:
        """Start ``python -m hsmc ARGS`` with stdout (the JSON report) and stderr captured."""
        proc = subprocess.Popen([sys.executable, "-m", "hsmc", *args], cwd=ROOT, env=ENV,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.procs.append(proc)
        return proc

    @staticmethod
    def finish(proc: subprocess.Popen[str], timeout: float = 30.0) -> tuple[int, str, str]:
        """Wait for a process (killing it on timeout) and return (rc, stdout, stderr)."""
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate(timeout=10)
            raise AssertionError(f"process timed out: {proc.args}\n{err[-3000:]}") from None
        return proc.returncode, out, err

    def report(self, proc: subprocess.Popen[str], timeout: float = 30.0) -> dict[str, Any]:
        """The one-line JSON report of a command that must exit 0."""
        rc, out, err = self.finish(proc, timeout)
        assert rc == 0, f"rc={rc}\n{err[-3000:]}"
        return json.loads(out.strip().splitlines()[-1])

    def close(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.kill()
                with contextlib.suppress(Exception):
                    p.communicate(timeout=10)


@pytest.fixture
def procs() -> Iterator[Processes]:
    p = Processes()
    try:
        yield p
    finally:
        p.close()


@pytest.fixture
def endpoint() -> str:
    """A loopback endpoint on a port that was free a moment ago."""
    from hsmc.service import loopback

    return loopback.endpoint(loopback.free_port())


@pytest.fixture
def zsession() -> Iterator[Callable[..., Any]]:
    """``zsession(connect, mode="peer")``: a zenoh session, closed at the end."""
    from hsmc.service import loopback

    opened: list[Any] = []

    def open_(connect: str, mode: str = "peer") -> Any:
        s = loopback.session(connect=connect, mode=mode)
        opened.append(s)
        return s

    try:
        yield open_
    finally:
        for s in opened:
            with contextlib.suppress(Exception):
                s.close()


def _messages(path: str | Path) -> list[tuple[str, bytes, str]]:
    from hsmc.mcap.reader import iter_mcap

    return [(k, p, e) for k, p, e, _ in iter_mcap(str(path))]


@pytest.fixture(scope="session")
def messages() -> Callable[[str | Path], list[tuple[str, bytes, str]]]:
    """``messages(path)``: (zenoh key, payload, encoding) of every message of an MCAP."""
    return _messages
