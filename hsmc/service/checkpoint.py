"""Checkpoints of a learner service: a directory with one learner snapshot per agent (the
library's safe ``Learner.save`` format) and ``service.json`` with each agent's stream state
(last seq, dimensions, counters). Every file is written to a temporary name and atomically
renamed, and ``service.json`` -- the index -- is replaced last, so a crash mid-write leaves the
previous checkpoint intact.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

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
        tmp = d / f".{_safe(agent)}.tmp.npz"
        proc.learner.save(str(tmp))
        os.replace(tmp, d / name)
        index["agents"][agent] = {"learner": name, **proc.stream_state()}
    tmp_index = d / f".{INDEX}.tmp"
    tmp_index.write_text(json.dumps(index, indent=1))
    os.replace(tmp_index, d / INDEX)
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
    out = {}
    for agent, entry in agents.items():
        path = d / entry["learner"]
        if not path.exists():
            raise ValueError(f"checkpoint {d}: missing learner snapshot {path.name}")
        out[agent] = (str(path), entry)
    return out
