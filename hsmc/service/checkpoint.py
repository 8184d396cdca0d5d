"""Checkpoints of a learner service: a directory with one learner snapshot per agent (the
library's safe ``Learner.save`` format) and ``service.json`` with each agent's stream state
(last seq, dimensions, counters). Every file is replaced atomically (``hsmc.persist``), and
``service.json`` -- the index -- last, so a crash mid-write leaves the previous checkpoint
intact.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

from ..persist import write_atomic

__all__ = ["save_checkpoint", "load_checkpoint"]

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
