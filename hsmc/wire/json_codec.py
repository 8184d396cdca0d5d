"""The plain JSON form of the wire contract (``application/json``), so that any zenoh client,
in any language and with no hsmc code, can feed the learner and read its estimates.

A message is either one sample (``{"seq": 7, "t": 0.07, "motor": [0.12], "sensor": [1.93]}``)
or a batch, where every field is a list with one entry per sample. The single form is
recognised by a scalar ``seq``.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

__all__ = [
    "SEQ_MAX", "loads", "dumps", "samples_fields", "truth_fields", "estimates_json",
    "estimates_fields",
]


SEQ_MAX = 2**53 - 1  # seq is an integer in 0..SEQ_MAX (exact in every JSON implementation)


def loads(payload: bytes) -> dict[str, Any]:
    """Parse a UTF-8 JSON object; ValueError (short reason) for anything else -- including
    UTF-16/32 text, nesting too deep for the parser and numbers too large for a float."""
    try:
        text = bytes(payload).decode("utf-8")
        obj = json.loads(text)
    except UnicodeDecodeError:
        raise ValueError("bad JSON: not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"bad JSON: {exc.msg}") from None
    except RecursionError:
        raise ValueError("bad JSON: nested too deeply") from None
    except (ValueError, OverflowError) as exc:  # e.g. a number with too many digits
        raise ValueError(f"bad JSON: {exc}") from None
    if not isinstance(obj, dict):
        raise ValueError("bad JSON: expected an object")
    return obj


def dumps(obj: dict[str, list[Any]], single: bool) -> bytes:
    """A compact JSON message of per-sample lists; ``single``: the one-sample form (each
    field its only entry)."""
    if single:  # per-sample lists become their one entry; message-level scalars stay
        obj = {k: v[0] if isinstance(v, list) else v for k, v in obj.items()}
    return json.dumps(obj, separators=(",", ":")).encode()


def _get(obj: dict[str, Any], name: str) -> Any:
    if name not in obj:
        raise ValueError(f"missing field {name!r}")
    return obj[name]


def _no_bools(value: Any, name: str) -> None:
    """Reject ``true``/``false`` anywhere in a numeric field (numpy would read them as 1/0);
    iterative, so any nesting depth is safe."""
    todo = [value]
    while todo:
        v = todo.pop()
        if isinstance(v, bool):
            raise ValueError(f"field {name!r}: expected numbers, got a boolean")
        if isinstance(v, list):
            todo.extend(v)


def _numbers(value: Any, name: str) -> np.ndarray:
    """``value`` (a number or nested lists of numbers) as a float array: strings, booleans,
    nulls, objects, ragged lists and numbers beyond float range are rejected."""
    try:
        arr = np.asarray(value)
        if arr.dtype.kind not in "iuf":
            raise ValueError
        arr = arr.astype(np.float64)
    except (TypeError, ValueError, OverflowError, RecursionError):
        raise ValueError(f"field {name!r}: expected numbers") from None
    return arr


def _rows(value: Any, name: str, n: int, single: bool) -> np.ndarray:
    """A vector field as an (n, dim) float array: a number or list per sample."""
    if single:
        arr = np.atleast_1d(_numbers(value, name))[None, :]
    else:
        if not isinstance(value, list):
            raise ValueError(f"field {name!r}: expected numbers")
        arr = _numbers(value, name)
        if arr.ndim == 1:
            arr = arr[:, None]
    if arr.ndim != 2:
        raise ValueError(f"field {name!r}: expected one flat vector per sample")
    if arr.shape[0] != n:
        raise ValueError(f"field {name!r}: {arr.shape[0]} entries for {n} samples")
    return arr


def _column(value: Any, name: str, dtype: type, single: bool) -> np.ndarray:
    try:
        if single:
            if isinstance(value, list | dict | str | bool) or value is None:
                raise TypeError
            return np.asarray([value], dtype=dtype)
        if not isinstance(value, list) or any(
            isinstance(v, list | dict | str | bool) or v is None for v in value
        ):
            raise TypeError
        return np.asarray(value, dtype=dtype)
    except (TypeError, ValueError, OverflowError, RecursionError):
        kind = "a number" if single else "a list of numbers"
        raise ValueError(f"field {name!r}: expected {kind}") from None


def _seq(obj: dict[str, Any]) -> tuple[np.ndarray, bool]:
    """The seq column: integers in 0..SEQ_MAX (``7`` or ``7.0``; not ``1e300``, ``-1``,
    ``2**63``, ``"7"`` or ``true``)."""
    raw = _get(obj, "seq")
    single = not isinstance(raw, list)
    values = [raw] if single else raw
    bad = "field 'seq': expected integers in 0..2^53-1"
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ValueError(bad)
        if isinstance(v, float) and not (v.is_integer() and 0 <= v <= SEQ_MAX):
            raise ValueError(bad)
        if isinstance(v, int) and not 0 <= v <= SEQ_MAX:
            raise ValueError(bad)
    return np.asarray([int(v) for v in values], dtype=np.int64), single


def samples_fields(payload: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                           Any, Any]:
    """(seq, t, motor, sensor, motor_kind, change_channels) from a JSON sample message (not
    yet range-checked; motor_kind "" and change_channels None when absent)."""
    obj = loads(payload)
    seq, single = _seq(obj)
    t = _column(_get(obj, "t"), "t", np.float64, single)
    if len(t) != len(seq):
        raise ValueError(f"field 't': {len(t)} entries for {len(seq)} samples")
    raw = bytes(payload)
    if b"true" in raw or b"false" in raw:  # rare: look for booleans numpy would accept
        for name in ("motor", "sensor"):
            _no_bools(_get(obj, name), name)
    motor = _rows(_get(obj, "motor"), "motor", len(seq), single)
    sensor = _rows(_get(obj, "sensor"), "sensor", len(seq), single)
    return seq, t, motor, sensor, obj.get("motor_kind", ""), obj.get("change_channels")


def truth_fields(payload: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(seq, label, d, phi) from a JSON truth message: ``seq`` and an integer ``label``
    (or ``config``, the simulator's name for it) per sample; ``d`` and ``phi`` are optional
    (NaN when absent), any other field is ignored."""
    obj = loads(payload)
    seq, single = _seq(obj)
    name = "label" if "label" in obj else "config"
    if name not in obj:
        raise ValueError("missing field 'label' (or 'config')")
    label = _column(obj[name], name, np.float64, single)
    if not np.all(np.isfinite(label)) or np.any(label != np.round(label)) or np.any(
        np.abs(label) > SEQ_MAX
    ):
        raise ValueError(f"field {name!r}: expected integers")
    cols = [label]
    for k in ("d", "phi"):
        cols.append(
            _column(obj[k], k, np.float64, single) if k in obj else np.full(len(seq), np.nan)
        )
    for k, c in zip((name, "d", "phi"), cols, strict=True):
        if len(c) != len(seq):
            raise ValueError(f"field {k!r}: {len(c)} entries for {len(seq)} samples")
    return seq, cols[0].astype(np.int64), cols[1], cols[2]


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def estimates_json(
    seq: np.ndarray,
    t: np.ndarray,
    states: np.ndarray,
    contexts: np.ndarray,
    context_ids: np.ndarray,
    posterior: np.ndarray,
    surprise: np.ndarray,
    single: bool,
) -> bytes:
    """The JSON estimate message; ``single`` gives the one-sample form."""
    ids = [str(int(c)) for c in context_ids]
    post = [dict(zip(ids, map(float, row), strict=True)) for row in np.asarray(posterior)]
    obj = {
        "seq": np.asarray(seq).tolist(),
        "t": [_finite(x) for x in np.asarray(t, dtype=float).tolist()],
        "state": np.asarray(states).tolist(),
        "contexts": np.asarray(contexts).tolist(),
        "posterior": post,
        "surprise": [_finite(x) for x in np.asarray(surprise, dtype=float).tolist()],
    }
    return dumps(obj, single=single and len(obj["seq"]) == 1)


def estimates_fields(payload: bytes) -> dict[str, Any]:
    """Arrays from a JSON estimate message (single or batch)."""
    obj = loads(payload)
    seq, single = _seq(obj)
    wrap = (lambda v: [v]) if single else (lambda v: v)
    post = wrap(_get(obj, "posterior"))
    ids = sorted({int(k) for row in post for k in row})
    col = {c: j for j, c in enumerate(ids)}
    p = np.zeros((len(post), len(ids)))
    for i, row in enumerate(post):
        for k, v in row.items():
            p[i, col[int(k)]] = v
    contexts = np.asarray(wrap(_get(obj, "contexts")), dtype=np.int64).reshape(len(seq), -1)
    surprise = [np.nan if v is None else v for v in wrap(_get(obj, "surprise"))]
    return {
        "seq": seq,
        "t": np.asarray([np.nan if v is None else v for v in wrap(_get(obj, "t"))], dtype=float),
        "state": np.asarray(wrap(_get(obj, "state")), dtype=np.int64),
        "contexts": contexts,
        "context_ids": np.asarray(ids, dtype=np.int64),
        "posterior": p,
        "surprise": np.asarray(surprise, dtype=float),
    }
