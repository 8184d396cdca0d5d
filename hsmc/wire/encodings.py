"""The one table of zenoh encodings: for each base encoding (the part before ``;``), the
codec that decodes its payloads and the MCAP message encoding it is recorded with.

A protobuf encoding names its message after the ``;`` (``application/protobuf;hsmc.
SampleBatch``). Untyped payloads (zenoh's default ``zenoh/bytes``, as sent by zenoh's
example programs) are read as JSON when they start with ``{``.
"""

from __future__ import annotations

__all__ = [
    "PROTOBUF_ENCODING", "JSON_ENCODING", "SAMPLES_PROTOBUF", "TRUTH_PROTOBUF",
    "ESTIMATES_PROTOBUF", "EVENT_PROTOBUF", "ENCODINGS", "UNTYPED",
    "base_of", "codec_of", "reply_encoding", "mcap_message_encoding", "zenoh_encoding_of",
]

PROTOBUF_ENCODING = "application/protobuf"
JSON_ENCODING = "application/json"
SAMPLES_PROTOBUF = "application/protobuf;hsmc.SampleBatch"
TRUTH_PROTOBUF = "application/protobuf;hsmc.TruthBatch"
ESTIMATES_PROTOBUF = "application/protobuf;hsmc.EstimateBatch"
EVENT_PROTOBUF = "application/protobuf;hsmc.Event"

# base encoding -> (codec that decodes it, MCAP message encoding it is recorded with).
# codec None: not accepted as input. MCAP None: recorded under its own name (MCAP's
# "json" means strict JSON, which a json5 payload need not be).
ENCODINGS: dict[str, tuple[str | None, str | None]] = {
    PROTOBUF_ENCODING: ("protobuf", "protobuf"),
    JSON_ENCODING: ("json", "json"),
    "text/json": ("json", "json"),
    "application/json5": ("json", None),
    "text/json5": ("json", None),
    "protobuf": (None, "protobuf"),  # MCAP's own names, accepted when recording
    "json": (None, "json"),
}
UNTYPED = {"", "zenoh/bytes", "zenoh/string", "text/plain", "application/octet-stream"}


def base_of(encoding: str) -> str:
    """The base of an encoding string, lower case: ``application/protobuf;X`` ->
    ``application/protobuf``."""
    return str(encoding or "").partition(";")[0].strip().lower()


def codec_of(encoding: str, payload: bytes = b"", full_name: str | None = None) -> str:
    """``"protobuf"`` or ``"json"`` for a zenoh encoding string; untyped payloads are
    sniffed as JSON. ``full_name``: the protobuf message expected (a different schema
    suffix is an error). ValueError for anything else."""
    enc = str(encoding or "")
    schema = enc.partition(";")[2]
    base = base_of(enc)
    codec = ENCODINGS.get(base, (None, None))[0]
    if codec == "protobuf":
        if schema and full_name and schema.strip() != full_name:
            raise ValueError(f"wrong schema {schema.strip()!r}, expected {full_name!r}")
        return codec
    if codec == "json":
        return codec
    if base in UNTYPED and bytes(payload[:64]).lstrip().startswith(b"{"):
        return "json"
    raise ValueError(f"unsupported encoding {enc!r}")


def reply_encoding(sample_encoding: str, payload: bytes = b"") -> str:
    """The encoding estimates go back in: the one the samples came in."""
    codec = codec_of(sample_encoding, payload)
    return ESTIMATES_PROTOBUF if codec == "protobuf" else JSON_ENCODING


def mcap_message_encoding(zenoh_encoding: str) -> str:
    """The MCAP message encoding of a zenoh encoding string (``application/protobuf;X`` ->
    ``protobuf``, JSON -> ``json``, anything else kept verbatim)."""
    return ENCODINGS.get(base_of(zenoh_encoding), (None, None))[1] or zenoh_encoding


def zenoh_encoding_of(message_encoding: str, schema_name: str | None = None) -> str:
    """The inverse, for MCAP channels that do not record their zenoh encoding."""
    if message_encoding == "json":
        return JSON_ENCODING
    if message_encoding == "protobuf":
        return PROTOBUF_ENCODING + (f";{schema_name}" if schema_name is not None else "")
    return message_encoding or "application/octet-stream"
