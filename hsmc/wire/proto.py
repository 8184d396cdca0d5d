"""The protobuf schema of the wire contract, built in code (no protoc step), plus a fast
numpy codec for it.

Why a hand codec: every array field is a *packed* repeated ``double`` or ``sfixed64``, whose
wire bytes are exactly the little-endian array, so encoding is ``tag + length + tobytes()`` and
decoding is ``np.frombuffer`` -- two orders of magnitude faster than going through generated
message objects. The bytes are ordinary protobuf: any decoder (protobuf, Foxglove, rerun's
MCAP importer) reads them with the descriptor below. Input we did not produce ourselves
(e.g. unpacked repeated fields from another encoder) falls back to the protobuf runtime.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.message import DecodeError

__all__ = ["FIELDS", "message_class", "file_descriptor_set", "encode_fields", "decode_fields"]

PACKAGE = "hsmc"
FILE_NAME = "hsmc/wire.proto"

_D = descriptor_pb2.FieldDescriptorProto
# message -> [(field name, number, protobuf type, repeated?)]; arrays are packed repeated.
FIELDS: dict[str, list[tuple[str, int, int, bool]]] = {
    "SampleBatch": [
        ("seq", 1, _D.TYPE_SFIXED64, True),
        ("t", 2, _D.TYPE_DOUBLE, True),
        ("motor_dim", 3, _D.TYPE_UINT32, False),
        ("motor", 4, _D.TYPE_DOUBLE, True),  # row-major (n, motor_dim)
        ("sensor_dim", 5, _D.TYPE_UINT32, False),
        ("sensor", 6, _D.TYPE_DOUBLE, True),  # row-major (n, sensor_dim)
        ("motor_kind", 7, _D.TYPE_STRING, False),  # "position" | "command" | "" (unsaid)
        ("change_channels", 8, _D.TYPE_SFIXED64, True),  # rate channels (empty: unsaid)
    ],
    "TruthBatch": [
        ("seq", 1, _D.TYPE_SFIXED64, True),
        ("config", 2, _D.TYPE_SFIXED64, True),
        ("d", 3, _D.TYPE_DOUBLE, True),
        ("phi", 4, _D.TYPE_DOUBLE, True),
    ],
    "EstimateBatch": [
        ("seq", 1, _D.TYPE_SFIXED64, True),
        ("t", 2, _D.TYPE_DOUBLE, True),
        ("state", 3, _D.TYPE_SFIXED64, True),
        ("n_levels", 4, _D.TYPE_UINT32, False),
        ("contexts", 5, _D.TYPE_SFIXED64, True),  # row-major (n, n_levels), level 1 first
        ("context_ids", 6, _D.TYPE_SFIXED64, True),  # level-1 ids, columns of posterior
        ("posterior", 7, _D.TYPE_DOUBLE, True),  # row-major (n, len(context_ids))
        ("surprise", 8, _D.TYPE_DOUBLE, True),  # bits
    ],
    "Event": [
        ("kind", 1, _D.TYPE_STRING, False),
        ("sample", 2, _D.TYPE_SINT64, False),
        ("json", 3, _D.TYPE_STRING, False),  # the full event as JSON text
    ],
}

_DTYPE = {_D.TYPE_DOUBLE: np.dtype("<f8"), _D.TYPE_SFIXED64: np.dtype("<i8")}


def _file_proto() -> descriptor_pb2.FileDescriptorProto:
    fp = descriptor_pb2.FileDescriptorProto(name=FILE_NAME, package=PACKAGE, syntax="proto3")
    for msg, fields in FIELDS.items():
        mp = fp.message_type.add(name=msg)
        for name, number, typ, repeated in fields:
            label = _D.LABEL_REPEATED if repeated else _D.LABEL_OPTIONAL
            mp.field.add(name=name, number=number, type=typ, label=label, json_name=name)
    return fp


_POOL = descriptor_pool.DescriptorPool()
_FILE_PROTO = _file_proto()
_POOL.Add(_FILE_PROTO)
_CLASSES: dict[str, Any] = {}


def message_class(full_name: str) -> Any:
    """The generated protobuf class for ``hsmc.<Message>`` (cached)."""
    if full_name not in _CLASSES:
        try:
            desc = _POOL.FindMessageTypeByName(full_name)
        except KeyError:
            raise ValueError(f"unknown message {full_name!r}") from None
        _CLASSES[full_name] = message_factory.GetMessageClass(desc)
    return _CLASSES[full_name]


def file_descriptor_set(full_name: str) -> bytes:
    """Serialized ``FileDescriptorSet`` containing ``full_name``: the MCAP schema data for
    schema encoding ``protobuf``."""
    message_class(full_name)  # validates the name
    return descriptor_pb2.FileDescriptorSet(file=[_FILE_PROTO]).SerializeToString()


def _varint(v: int) -> bytes:
    v &= (1 << 64) - 1
    out = bytearray()
    while True:
        b = v & 0x7F
        v >>= 7
        if v:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


_TAG = {(number, wtype): _varint(number << 3 | wtype)
        for fields in FIELDS.values() for _, number, _, _ in fields for wtype in (0, 2)}
_SHORT = [bytes((i,)) for i in range(0x80)]  # lengths under 128: one byte, precomputed


def _length(n: int) -> bytes:
    return _SHORT[n] if n < 0x80 else _varint(n)


def encode_fields(msg: str, values: dict[str, Any]) -> bytes:
    """Serialize ``values`` (arrays for repeated fields, ints/str for scalars) as ``msg``.
    Tags come from a table: a single sample's estimate is eight fields, and building each
    tag's varint anew was a third of its encoding time."""
    parts: list[bytes] = []
    for name, number, typ, repeated in FIELDS[msg]:
        v = values.get(name)
        if v is None:
            continue
        if repeated:
            raw = np.ascontiguousarray(v, dtype=_DTYPE[typ]).tobytes()
            if raw:
                parts += [_TAG[number, 2], _length(len(raw)), raw]
        elif typ == _D.TYPE_STRING:
            raw = str(v).encode()
            if raw:
                parts += [_TAG[number, 2], _length(len(raw)), raw]
        elif typ == _D.TYPE_SINT64:
            iv = int(v)
            if iv:
                parts += [_TAG[number, 0], _varint((iv << 1) ^ (iv >> 63))]
        elif int(v):
            parts += [_TAG[number, 0], _varint(int(v))]
    return b"".join(parts)


def _read_varint(buf: bytes, pos: int) -> tuple[int, int]:
    if pos < len(buf) and buf[pos] < 0x80:  # one byte: every key, and lengths under 128
        return buf[pos], pos + 1
    result = shift = 0
    while True:
        if pos >= len(buf) or shift > 63:
            raise ValueError("truncated or invalid varint")
        b = buf[pos]
        pos += 1
        result |= (b & 0x7F) << shift
        if not b & 0x80:
            return result, pos
        shift += 7


_BY_NUMBER = {msg: {f[1]: f for f in fields} for msg, fields in FIELDS.items()}


def _fast_decode(msg: str, buf: bytes) -> dict[str, Any] | None:
    """Decode what ``encode_fields`` writes; None when the bytes use another (valid) layout."""
    by_number = _BY_NUMBER[msg]
    out: dict[str, Any] = {}
    pos, n = 0, len(buf)
    while pos < n:
        key, pos = _read_varint(buf, pos)
        number, wtype = key >> 3, key & 7
        field = by_number.get(number)
        if wtype == 2:
            length, pos = _read_varint(buf, pos)
            if pos + length > n:
                raise ValueError("truncated protobuf field")
            chunk = buf[pos : pos + length]
            pos += length
            if field is None:
                continue
            name, _, typ, repeated = field
            if repeated:
                if name in out or length % 8:
                    return None  # split or odd packing: let the runtime handle it
                out[name] = np.frombuffer(chunk, dtype=_DTYPE[typ])
            elif typ == _D.TYPE_STRING:
                out[name] = chunk.decode("utf-8", errors="replace")
            else:
                return None
        elif wtype == 0:
            v, pos = _read_varint(buf, pos)
            if field is None:
                continue
            if field[3]:
                return None
            if field[2] == _D.TYPE_SINT64:
                v = (v >> 1) ^ -(v & 1)
            out[field[0]] = v
        elif wtype in (1, 5):
            if field is not None:
                return None
            pos += 8 if wtype == 1 else 4
        else:
            raise ValueError(f"unsupported protobuf wire type {wtype}")
    if pos != n:
        raise ValueError("truncated protobuf message")
    return out


def decode_fields(msg: str, buf: bytes) -> dict[str, Any]:
    """Parse ``buf`` as ``msg`` into {field: numpy array | int | str}; missing repeated fields
    are empty arrays, missing scalars 0 / "". Raises ValueError on malformed bytes."""
    out = _fast_decode(msg, bytes(buf))
    if out is None:
        cls = message_class(f"{PACKAGE}.{msg}")
        try:
            m = cls.FromString(bytes(buf))
        except DecodeError as exc:
            raise ValueError(f"not a valid {PACKAGE}.{msg}: {exc}") from None
        out = {}
        for name, _, typ, repeated in FIELDS[msg]:
            v = getattr(m, name)
            out[name] = np.array(list(v), dtype=_DTYPE[typ]) if repeated else v
    for name, _, typ, repeated in FIELDS[msg]:
        if name not in out:
            if repeated:
                out[name] = np.empty(0, dtype=_DTYPE[typ])
            else:
                out[name] = "" if typ == _D.TYPE_STRING else 0
    return out
