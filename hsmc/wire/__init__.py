"""Payload codecs of the wire contract: protobuf (tagged ``application/protobuf;hsmc.<Msg>``)
and plain JSON (``application/json``) with the same field names.

Used by the zenoh service, the MCAP recorder/replayer and offline learning, so that every path
decodes and validates samples identically. Every decoder raises ``ValueError`` with a short
reason on malformed input -- the service counts, reports and drops such messages.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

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


def _is_json(payload: bytes, encoding: str, message: str) -> bool:
    """After the size check: True for a JSON payload, False for protobuf ``hsmc.<message>``
    (ValueError for an oversize payload, another schema or an unknown encoding)."""
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise ValueError(f"oversize payload ({len(payload)} bytes > {MAX_PAYLOAD_BYTES})")
    return codec_of(encoding, payload, f"hsmc.{message}") == "json"


def _check_rows(arr: np.ndarray, name: str) -> None:
    if arr.shape[1] < 1 or arr.shape[1] > MAX_DIM:
        raise ValueError(f"field {name!r}: dimension {arr.shape[1]} outside 1..{MAX_DIM}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"field {name!r}: non-finite value")


def decode_samples(payload: bytes, encoding: str) -> SampleBatch:
    """Decode and validate a sample message (one sample or a batch)."""
    if _is_json(payload, encoding, "SampleBatch"):
        seq, t, motor, sensor = json_codec.samples_fields(payload)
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
    n = len(seq)
    if n == 0:
        raise ValueError("empty batch")
    if n > MAX_BATCH:
        raise ValueError(f"oversize batch ({n} samples > {MAX_BATCH})")
    _check_rows(motor, "motor")
    _check_rows(sensor, "sensor")
    if not np.all(np.isfinite(t)):
        raise ValueError("field 't': non-finite value")
    return SampleBatch(seq=seq, t=t, motor=motor, sensor=sensor)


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
        },
    )


def decode_truth(payload: bytes, encoding: str) -> TruthBatch:
    """Decode a ground-truth message."""
    if _is_json(payload, encoding, "TruthBatch"):
        seq, config, d, phi = json_codec.truth_fields(payload)
    else:
        f = decode_fields("TruthBatch", payload)
        seq, config, d, phi = f["seq"], f["config"], f["d"], f["phi"]
        if not len(seq) == len(config) == len(d) == len(phi):
            raise ValueError("truth fields differ in length")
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


def decode_event(payload: bytes, encoding: str) -> dict[str, Any]:
    """Inverse of ``encode_event``."""
    if codec_of(encoding, payload, "hsmc.Event") == "json":
        return json_codec.loads(payload)
    f = decode_fields("Event", payload)
    return json_codec.loads(f["json"].encode()) if f["json"] else {"kind": f["kind"]}
