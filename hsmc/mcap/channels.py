"""How hsmc lays zenoh traffic out in MCAP: one channel per (zenoh key, encoding), topic
``/`` + key, the zenoh key and encoding in the channel metadata (so replay is the exact
inverse of recording), protobuf schemas as ``FileDescriptorSet``, and the names of the
metadata records. Reader, writer, ``hsmc mcap info`` and ``hsmc replay`` all use these.
"""

from __future__ import annotations

from typing import Any

from ..wire import file_descriptor_set
from ..wire.encodings import mcap_message_encoding, zenoh_encoding_of
from ..wire.keys import MESSAGE_OF

__all__ = [
    "META_KEY", "META_ENCODING", "META_DERIVED", "RUN_METADATA", "RECORD_METADATA",
    "topic_of", "channel_key", "channel_encoding", "is_derived", "schema_name_for",
    "schema_data", "json_schema",
]

META_KEY = "zenoh_key"
META_ENCODING = "zenoh_encoding"
META_DERIVED = "hsmc_derived"  # "true": written for viewers only, never replayed
RUN_METADATA = "hsmc.run"  # hsmc version, run id, command, config, scenario, world
RECORD_METADATA = "hsmc.record"  # what ``hsmc record`` recorded


def topic_of(key: str) -> str:
    """The MCAP topic of a zenoh key: ``/`` + key."""
    return "/" + key.lstrip("/")


def channel_metadata(key: str, encoding: str, derived: bool) -> dict[str, str]:
    """The metadata of the channel of ``key`` in ``encoding``."""
    meta = {META_KEY: key, META_ENCODING: encoding}
    if derived:
        meta[META_DERIVED] = "true"
    return meta


def channel_key(channel: Any) -> str:
    """The zenoh key of an MCAP channel: its metadata, else the topic without the slash."""
    return channel.metadata.get(META_KEY) or channel.topic.lstrip("/")


def channel_encoding(channel: Any, schema: Any | None = None) -> str:
    """The zenoh encoding of an MCAP channel: its metadata, else derived from the MCAP
    message encoding (and schema name for protobuf)."""
    enc = channel.metadata.get(META_ENCODING)
    if enc:
        return enc
    return zenoh_encoding_of(channel.message_encoding, schema.name if schema else None)


def is_derived(channel: Any) -> bool:
    """A channel written for viewers only (e.g. the ``foxglove.Log`` view of the events)."""
    return channel.metadata.get(META_DERIVED) == "true"


def schema_name_for(key: str, zenoh_encoding: str) -> str | None:
    """The protobuf full name of a protobuf channel: the encoding's schema suffix if it has
    one, else the wire contract's message for the key's last segment."""
    if mcap_message_encoding(zenoh_encoding) != "protobuf":
        return None
    if ";" in zenoh_encoding:
        name = zenoh_encoding.split(";", 1)[1].strip()
        if name:
            return name
    return MESSAGE_OF.get(key.rstrip("/").rsplit("/", 1)[-1])


def schema_data(full_name: str) -> bytes | None:
    """The ``FileDescriptorSet`` of a wire-contract message (None for other names)."""
    try:
        return file_descriptor_set(full_name)
    except ValueError:
        return None


_JSON_TYPES = {"double": "number", "sfixed64": "integer", "uint32": "integer",
               "sint64": "integer", "string": "string"}


def json_schema(full_name: str) -> bytes | None:
    """A JSON Schema (MCAP schema encoding ``jsonschema``) for the JSON form of a
    wire-contract message: each field a value or a list of values (single and batch
    form); None for other names."""
    import json

    from google.protobuf import descriptor_pb2

    from ..wire.proto import FIELDS

    msg = full_name.removeprefix("hsmc.")
    if msg not in FIELDS:
        return None
    t = descriptor_pb2.FieldDescriptorProto
    names = {t.TYPE_DOUBLE: "double", t.TYPE_SFIXED64: "sfixed64", t.TYPE_UINT32: "uint32",
             t.TYPE_SINT64: "sint64", t.TYPE_STRING: "string"}
    props: dict[str, Any] = {}
    for name, _, typ, repeated in FIELDS[msg]:
        base = {"type": _JSON_TYPES[names[typ]]}
        props[name] = {"anyOf": [base, {"type": "array"}]} if repeated else base
    if msg == "EstimateBatch":  # JSON carries the posterior as {context id: probability}
        props["posterior"] = {"anyOf": [{"type": "object"}, {"type": "array"}]}
        props["contexts"] = {"type": "array"}
    required = {"SampleBatch": ["seq", "t", "motor", "sensor"], "TruthBatch": ["seq"],
                "EstimateBatch": ["seq"], "Event": ["kind"]}[msg]
    doc = {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": full_name,
           "type": "object", "properties": props, "required": required}
    return json.dumps(doc).encode()
