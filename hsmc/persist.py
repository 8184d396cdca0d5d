"""Snapshots as bytes and files, outside the pure core.

A state dict (named numpy arrays plus one JSON-able record under ``meta``, as
``Learner.state_dict()`` gives) is stored as a compressed ``.npz`` and read back with
``allow_pickle=False``, so a snapshot can never execute code. Files are replaced
atomically (temporary file, fsync, rename): the previous file survives a crash mid-write.
``Learner.save``/``load`` and the service's checkpoints both write through here.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from collections.abc import Callable, Mapping
from typing import Any, TypeVar

import numpy as np

__all__ = ["dumps", "loads", "save", "load", "write_atomic"]

T = TypeVar("T")
META = "meta"  # the one JSON record of a state dict


def dumps(state: Mapping[str, Any]) -> bytes:
    """``.npz`` bytes of a state dict (the ``meta`` record stored as JSON text)."""
    arrays = {k: (np.frombuffer(json.dumps(v).encode(), dtype=np.uint8) if k == META else v)
              for k, v in state.items()}
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


MAX_UNPACKED = 4 * 1024**3  # bytes a snapshot may expand to (a zip bomb is refused)


def loads(data: bytes) -> dict[str, Any]:
    """The state dict of :func:`dumps` bytes; ValueError if they are not a snapshot
    (truncated, damaged, a zip bomb, pickled objects: whatever the bytes, a ValueError)."""
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            unpacked = sum(i.file_size for i in zf.infolist())
        if unpacked > MAX_UNPACKED:
            raise ValueError(f"it would unpack to {unpacked} bytes")
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            state = {k: z[k] for k in z.files}
    except Exception as exc:  # untrusted bytes: BadZipFile, zlib.error, EOFError, ...
        raise ValueError(f"not a readable hsmc snapshot ({type(exc).__name__}: {exc})") from None
    if META not in state:
        raise ValueError("not an hsmc snapshot (no meta record)")
    try:
        state[META] = json.loads(bytes(state[META]).decode())
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError, TypeError) as exc:
        raise ValueError(f"not an hsmc snapshot (unreadable meta record: {exc})") from None
    return state


def write_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Replace the file at ``path`` by ``data``: a temporary file beside it, fsync, rename."""
    tmp = f"{os.fspath(path)}.tmp"
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def save(path: str | os.PathLike[str], state: Mapping[str, Any]) -> None:
    """Write a state dict as a snapshot file, atomically."""
    write_atomic(path, dumps(state))


def load(path: str | os.PathLike[str], build: Callable[[dict[str, Any]], T]) -> T:
    """``build(state)`` for the snapshot file at ``path``; every ValueError names the path."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as exc:
        raise ValueError(f"cannot read snapshot {os.fspath(path)!r}: {exc}") from None
    try:
        return build(loads(data))
    except ValueError as exc:
        raise ValueError(f"{os.fspath(path)!r}: {exc}") from None
