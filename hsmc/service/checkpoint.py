"""Checkpoints of a learner service: a directory with one learner snapshot per agent (the
library's safe ``Learner.save`` format) and ``service.json`` with each agent's stream state
(last seq, dimensions, counters). Every file is replaced atomically (``hsmc.persist``), and
``service.json`` -- the index -- last, so a crash mid-write leaves the previous checkpoint
intact.

:class:`Checkpointer` writes incrementally, for services with many agents: only agents
that learned something since their last snapshot are saved, a few per call within a time
budget, so a checkpoint never blocks ingestion for long. Each snapshot goes to a new file
name (``<agent>.<generation>.npz``) that the index names together with the stream state
of the same moment, so a crash between a snapshot and the index leaves a consistent pair.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

from ..persist import write_atomic

__all__ = ["save_checkpoint", "load_checkpoint", "Checkpointer"]

INDEX = "service.json"


def _safe(agent: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", agent)


def save_checkpoint(directory: str | os.PathLike[str], processors: dict[str, Any]) -> Path:
    """Write every agent's learner and stream state under ``directory``."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    index: dict[str, Any] = {"version": 1, "agents": {}}
    for agent, proc in processors.items():
        name = f"{_safe(agent)}.npz"
        proc.learner.save(d / name)
        index["agents"][agent] = {"learner": name, **proc.stream_state()}
    write_atomic(d / INDEX, json.dumps(index, indent=1).encode())
    return d / INDEX


class Checkpointer:
    """Incremental checkpoints of a service's agents into ``directory``."""

    def __init__(self, directory: str | os.PathLike[str]) -> None:
        self.dir = Path(directory)
        self.entries: dict[str, dict[str, Any]] = {}  # the index, per agent
        self.saved: dict[str, int] = {}  # samples each agent had at its last snapshot
        self.generation = 0

    def dirty(self, processors: dict[str, Any]) -> list[str]:
        """Agents that learned since their last snapshot, longest unsaved first."""
        out = [a for a, p in processors.items() if self.saved.get(a) != p.learner.n_samples]
        return sorted(out, key=lambda a: self.saved.get(a, -1))

    def step(self, processors: dict[str, Any], budget_s: float | None = None) -> int:
        """Save dirty agents until ``budget_s`` seconds are spent (all when None), then
        write the index. Returns how many were saved."""
        import time

        t0 = time.monotonic()
        self.dir.mkdir(parents=True, exist_ok=True)
        stale, done = [], 0
        for agent in self.dirty(processors):
            if budget_s is not None and done and time.monotonic() - t0 >= budget_s:
                break
            proc = processors[agent]
            self.generation += 1
            name = f"{_safe(agent)}.{self.generation}.npz"
            proc.learner.save(self.dir / name)
            old = self.entries.get(agent, {}).get("learner")
            if old:
                stale.append(old)
            self.entries[agent] = {"learner": name, **proc.stream_state()}
            self.saved[agent] = proc.learner.n_samples
            done += 1
        if done:
            index = {"version": 1, "agents": self.entries}
            write_atomic(self.dir / INDEX, json.dumps(index, indent=1).encode())
            for name in stale:  # only once the index no longer names them
                (self.dir / name).unlink(missing_ok=True)
        return done


def load_checkpoint(directory: str | os.PathLike[str]) -> dict[str, tuple[str, dict[str, Any]]]:
    """{agent: (learner snapshot path, stream state)}; ValueError if absent or unreadable."""
    d = Path(directory)
    try:
        index = json.loads((d / INDEX).read_text())
        agents = index["agents"]
    except FileNotFoundError:
        raise ValueError(f"no checkpoint at {d} (missing {INDEX})") from None
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise ValueError(f"unreadable checkpoint index {d / INDEX}: {exc}") from None
    if not isinstance(agents, dict):
        raise ValueError(f"unreadable checkpoint index {d / INDEX}: 'agents' is not an object")
    out = {}
    for agent, entry in agents.items():
        name = entry.get("learner") if isinstance(entry, dict) else None
        if not isinstance(name, str) or Path(name).name != name or not name.endswith(".npz"):
            raise ValueError(f"checkpoint {d}: agent {agent!r} has no valid learner file name "
                             f"(got {name!r})")
        path = d / name
        if not path.exists():
            raise ValueError(f"checkpoint {d}: missing learner snapshot {path.name}")
        out[agent] = (str(path), entry)
    return out
