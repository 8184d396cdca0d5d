"""Payload codecs of the wire contract: protobuf (tagged ``application/protobuf;hsmc.<Msg>``)
and plain JSON (``application/json``) with the same field names.

Used by the zenoh service, the MCAP recorder/replayer and offline learning, so that every path
decodes and validates samples identically. Every decoder raises ``ValueError`` with a short
reason on malformed input -- the service counts, reports and drops such messages.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

from ..core.validate import SMALL, all_finite
from ..types import SampleBatch, TruthBatch
from . import json_codec
from .encodings import (
    ESTIMATES_PROTOBUF,
    EVENT_PROTOBUF,
    JSON_ENCODING,
    PROTOBUF_ENCODING,
    SAMPLES_PROTOBUF,
    TRUTH_PROTOBUF,
    codec_of,
    reply_encoding,
)
from .proto import decode_fields, encode_fields, file_descriptor_set, message_class

__all__ = [
    "PROTOBUF_ENCODING",
    "JSON_ENCODING",
    "SAMPLES_PROTOBUF",
    "TRUTH_PROTOBUF",
    "ESTIMATES_PROTOBUF",
    "EVENT_PROTOBUF",
    "MAX_PAYLOAD_BYTES",
    "MAX_BATCH",
    "MAX_DIM",
    "SEQ_MAX",
    "MAX_REPLY_BYTES",
    "encode_estimate_parts",
    "codec_of",
    "reply_encoding",
    "decode_samples",
    "encode_samples",
    "decode_truth",
    "encode_truth",
    "encode_estimates",
    "decode_estimates",
    "encode_event",
    "decode_event",
    "file_descriptor_set",
    "message_class",
]

MAX_PAYLOAD_BYTES = 16 * 1024 * 1024  # larger messages are rejected as oversize
MAX_BATCH = 100_000  # samples per message
MAX_DIM = 1024  # motor / sensor dimension
SEQ_MAX = json_codec.SEQ_MAX  # seq range: 0..2^53-1
MOTOR_KINDS = ("", "position", "command")  # "" = the publisher does not say
MAX_REPLY_BYTES = 4 * 1024 * 1024  # estimates for one message are split into parts this size

_F = TypeVar("_F", bound=Callable[..., Any])


def _guard(fn: _F) -> _F:
    """Every decoder failure is a ValueError with a short reason: whatever the bytes do to
    the parsers (deep nesting, huge numbers, odd types), the caller counts one malformed
    message and carries on."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except ValueError:
            raise
        except (TypeError, KeyError, IndexError, AttributeError, OverflowError,
                RecursionError, MemoryError, UnicodeError) as exc:
            raise ValueError(f"malformed message ({type(exc).__name__}: {exc})"[:200]) from None

    return wrapper  # type: ignore[return-value]




def _check_seq_range(seq: np.ndarray) -> None:
    if not len(seq):
        return
    lo, hi = (min(v := seq.tolist()), max(v)) if len(seq) <= SMALL else (seq.min(), seq.max())
    if int(lo) < 0 or int(hi) > SEQ_MAX:
        raise ValueError("field 'seq': expected integers in 0..2^53-1")


def _is_json(payload: bytes, encoding: str, message: str) -> bool:
    """After the size check: True for a JSON payload, False for protobuf ``hsmc.<message>``
    (ValueError for an oversize payload, another schema or an unknown encoding)."""
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise ValueError(f"oversize payload ({len(payload)} bytes > {MAX_PAYLOAD_BYTES})")
    return codec_of(encoding, payload, f"hsmc.{message}") == "json"


def _check_rows(arr: np.ndarray, name: str) -> None:
    if arr.shape[1] < 1 or arr.shape[1] > MAX_DIM:
        raise ValueError(f"field {name!r}: dimension {arr.shape[1]} outside 1..{MAX_DIM}")
    if not all_finite(arr):
        raise ValueError(f"field {name!r}: non-finite value")


@_guard
def decode_samples(payload: bytes, encoding: str) -> SampleBatch:
    """Decode and validate a sample message (one sample or a batch)."""
    if _is_json(payload, encoding, "SampleBatch"):
        seq, t, motor, sensor, kind, channels = json_codec.samples_fields(payload)
    else:
        f = decode_fields("SampleBatch", payload)
        seq, t = f["seq"], f["t"]
        n = len(seq)
        for name in ("motor", "sensor"):
            dim = int(f[f"{name}_dim"])
            if dim < 1 or dim > MAX_DIM:
                raise ValueError(f"field '{name}_dim': {dim} outside 1..{MAX_DIM}")
            if len(f[name]) != n * dim:
                raise ValueError(f"field {name!r}: {len(f[name])} values for {n}x{dim}")
        if len(t) != n:
            raise ValueError(f"field 't': {len(t)} entries for {n} samples")
        motor = f["motor"].reshape(n, int(f["motor_dim"]))
        sensor = f["sensor"].reshape(n, int(f["sensor_dim"]))
        kind = f["motor_kind"]
        channels = f["change_channels"].tolist()
    n = len(seq)
    if n == 0:
        raise ValueError("empty batch")
    if n > MAX_BATCH:
        raise ValueError(f"oversize batch ({n} samples > {MAX_BATCH})")
    _check_seq_range(seq)
    _check_rows(motor, "motor")
    _check_rows(sensor, "sensor")
    if not all_finite(t):
        raise ValueError("field 't': non-finite value")
    kind = "" if kind is None else kind  # JSON null: the publisher does not say
    if kind not in MOTOR_KINDS:
        raise ValueError(f"field 'motor_kind': expected 'position' or 'command', got "
                         f"{str(kind)[:40]!r}")
    return SampleBatch(seq=seq, t=t, motor=motor, sensor=sensor, motor_kind=kind,
                       change_channels=_channels(channels, sensor.shape[1]))


def _channels(raw: Any, n_sensor: int) -> tuple[int, ...]:
    """The declared change channels: distinct sensor column indices (None or [] unsaid)."""
    if raw is None:
        return ()
    bad = (f"field 'change_channels': expected distinct sensor channel indices in "
           f"0..{n_sensor - 1}")
    if not isinstance(raw, list) or len(raw) > n_sensor:
        raise ValueError(bad)
    for c in raw:
        if isinstance(c, bool) or not isinstance(c, int) or not 0 <= c < n_sensor:
            raise ValueError(bad)
    if len(set(raw)) != len(raw):
        raise ValueError(bad)
    return tuple(raw)


def encode_samples(batch: SampleBatch, encoding: str = SAMPLES_PROTOBUF) -> bytes:
    """Encode a sample batch (JSON: single form when it holds one sample)."""
    motor = np.asarray(batch.motor, dtype=np.float64).reshape(len(batch), -1)
    sensor = np.asarray(batch.sensor, dtype=np.float64).reshape(len(batch), -1)
    if codec_of(encoding, b"{") == "json":
        obj: dict[str, Any] = {
            "seq": np.asarray(batch.seq).tolist(),
            "t": np.asarray(batch.t, dtype=float).tolist(),
            "motor": motor.tolist(),
            "sensor": sensor.tolist(),
        }
        if batch.motor_kind:
            obj["motor_kind"] = batch.motor_kind
        if batch.change_channels:
            # a tuple: message-level, so the one-sample form must not unwrap it (a list)
            obj["change_channels"] = tuple(int(c) for c in batch.change_channels)
        return json_codec.dumps(obj, single=len(batch) == 1)
    return encode_fields(
        "SampleBatch",
        {
            "seq": batch.seq,
            "t": batch.t,
            "motor_dim": motor.shape[1],
            "motor": motor,
            "sensor_dim": sensor.shape[1],
            "sensor": sensor,
            "motor_kind": batch.motor_kind or None,
            "change_channels": np.asarray(batch.change_channels, dtype=np.int64),
        },
    )


@_guard
def decode_truth(payload: bytes, encoding: str) -> TruthBatch:
    """Decode a ground-truth message."""
    if _is_json(payload, encoding, "TruthBatch"):
        seq, config, d, phi = json_codec.truth_fields(payload)
    else:
        f = decode_fields("TruthBatch", payload)
        seq, config, d, phi = f["seq"], f["config"], f["d"], f["phi"]
        # d and phi are the simulator's: optional for anyone else's truth
        d = d if len(d) else np.full(len(seq), np.nan)
        phi = phi if len(phi) else np.full(len(seq), np.nan)
        if not len(seq) == len(config) == len(d) == len(phi):
            raise ValueError("truth fields differ in length")
    if len(seq) == 0:
        raise ValueError("empty truth message")
    if len(seq) > MAX_BATCH:
        raise ValueError(f"oversize batch ({len(seq)} samples > {MAX_BATCH})")
    _check_seq_range(seq)
    return TruthBatch(seq=seq, config=config, d=d, phi=phi)


def encode_truth(truth: TruthBatch, encoding: str = TRUTH_PROTOBUF) -> bytes:
    """Encode a ground-truth batch."""
    cols = {"seq": truth.seq, "config": truth.config, "d": truth.d, "phi": truth.phi}
    if codec_of(encoding, b"{") == "json":
        obj = {k: np.asarray(v).tolist() for k, v in cols.items()}
        return json_codec.dumps(obj, single=len(truth) == 1)
    return encode_fields("TruthBatch", cols)


def encode_estimates(batch: SampleBatch, est: Any, encoding: str) -> bytes:
    """Encode the learner's estimates for ``batch`` (an ``hsmc.Estimate``) in the codec of
    ``encoding`` (a sample or an estimate encoding; JSON single form for one sample)."""
    contexts = np.asarray(est.contexts, dtype=np.int64).reshape(len(batch), -1)
    ids = np.asarray(est.context_ids, dtype=np.int64)
    post = np.asarray(est.posterior, dtype=np.float64).reshape(len(batch), len(ids))
    if codec_of(encoding, b"{") == "json":
        return json_codec.estimates_json(
            batch.seq, batch.t, est.states, contexts, ids, post, est.surprise, single=True
        )
    return encode_fields(
        "EstimateBatch",
        {
            "seq": batch.seq,
            "t": batch.t,
            "state": np.asarray(est.states, dtype=np.int64),
            "n_levels": contexts.shape[1],
            "contexts": contexts,
            "context_ids": ids,
            "posterior": post,
            "surprise": np.asarray(est.surprise, dtype=np.float64),
        },
    )


def encode_estimate_parts(
    batch: SampleBatch, est: Any, encoding: str
) -> list[tuple[SampleBatch, Any, bytes]]:
    """``encode_estimates`` split into consecutive parts of whole samples, each about
    ``MAX_REPLY_BYTES`` at most (one part for ordinary batches): a 100 000-sample batch with
    hundreds of contexts gives several well-formed messages, never one beyond the decoders'
    16 MiB limit. Returns (rows of the batch, their estimates, the encoded part)."""
    n = len(batch)
    n_ids = len(np.asarray(est.context_ids))
    levels = np.asarray(est.contexts).reshape(n, -1).shape[1]
    width = 4 + levels + n_ids  # numbers per sample
    per_sample = width * (8 if codec_of(encoding, b"{") == "protobuf" else 32) + 64
    step = max(1, MAX_REPLY_BYTES // per_sample)
    if n <= step:
        return [(batch, est, encode_estimates(batch, est, encoding))]
    parts = []
    for a in range(0, n, step):
        rows = slice(a, min(n, a + step))
        sub = SampleBatch(batch.seq[rows], batch.t[rows], batch.motor[rows], batch.sensor[rows])
        sub_est = _rows_of(est, rows, n)
        parts.append((sub, sub_est, encode_estimates(sub, sub_est, encoding)))
    return parts


def _rows_of(est: Any, rows: slice, n: int) -> Any:
    """The estimate of rows ``rows`` (every per-sample array sliced; context_ids kept)."""
    import copy

    out = copy.copy(est)
    for name, value in vars(est).items():
        if name != "context_ids" and isinstance(value, np.ndarray) and len(value) == n:
            object.__setattr__(out, name, value[rows])
    return out


@_guard
def decode_estimates(payload: bytes, encoding: str) -> dict[str, np.ndarray]:
    """Estimates as arrays: seq, t, state (n,), contexts (n, levels), context_ids (K,),
    posterior (n, K), surprise (n,)."""
    if _is_json(payload, encoding, "EstimateBatch"):
        return json_codec.estimates_fields(payload)
    f = decode_fields("EstimateBatch", payload)
    n = len(f["seq"])
    levels = int(f["n_levels"])
    k = len(f["context_ids"])
    if len(f["contexts"]) != n * levels or len(f["posterior"]) != n * k:
        raise ValueError("estimate fields do not match their shapes")
    return {
        "seq": f["seq"],
        "t": f["t"],
        "state": f["state"],
        "contexts": f["contexts"].reshape(n, levels),
        "context_ids": f["context_ids"],
        "posterior": f["posterior"].reshape(n, k),
        "surprise": f["surprise"],
    }


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


def encode_event(event: dict[str, Any], encoding: str = JSON_ENCODING) -> bytes:
    """Encode an event dict (``kind`` plus any JSON-able fields)."""
    text = json.dumps(event, separators=(",", ":"), default=_jsonable)
    if codec_of(encoding, b"{") == "json":
        return text.encode()
    sample = event.get("sample", 0)
    return encode_fields(
        "Event",
        {
            "kind": str(event.get("kind", "")),
            "sample": int(sample) if isinstance(sample, int | np.integer) else 0,
            "json": text,
        },
    )


@_guard
def decode_event(payload: bytes, encoding: str) -> dict[str, Any]:
    """Inverse of ``encode_event``."""
    if codec_of(encoding, payload, "hsmc.Event") == "json":
        return json_codec.loads(payload)
    f = decode_fields("Event", payload)
    return json_codec.loads(f["json"].encode()) if f["json"] else {"kind": f["kind"]}
