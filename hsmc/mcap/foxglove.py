"""The ``foxglove.Log`` view of hsmc's events, written to MCAP beside ``hsmc.Event`` so
Foxglove's Log panel and rerun's MCAP importer (a ``TextLog``) show them as text.
Built in code like the wire schema; the channel is marked derived and never replayed."""

from __future__ import annotations

from typing import Any

__all__ = ["FOXGLOVE_LOG", "SCHEMA_NAME", "foxglove_log_schema", "log_message"]

SCHEMA_NAME = "foxglove.Log"
FOXGLOVE_LOG = f"application/protobuf;{SCHEMA_NAME}"
_LEVELS = {"DEBUG": 1, "INFO": 2, "WARN": 3, "ERROR": 4}
_foxglove: tuple[Any, bytes] | None = None


def foxglove_log_schema() -> tuple[Any, bytes]:
    """(message class, FileDescriptorSet) of ``foxglove.Log``, built in code like the wire
    schema, so Foxglove's Log panel and rerun's importer show events as text."""
    global _foxglove
    if _foxglove is None:
        from google.protobuf import descriptor_pb2, descriptor_pool, message_factory, timestamp_pb2

        ts = descriptor_pb2.FileDescriptorProto()
        timestamp_pb2.DESCRIPTOR.CopyToProto(ts)
        fp = descriptor_pb2.FileDescriptorProto(
            name="foxglove/Log.proto", package="foxglove", syntax="proto3",
            dependency=["google/protobuf/timestamp.proto"],
        )
        msg = fp.message_type.add(name="Log")
        lv = msg.enum_type.add(name="Level")
        for i, n in enumerate(["UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL"]):
            lv.value.add(name=n, number=i)
        F = descriptor_pb2.FieldDescriptorProto
        for name, num, typ, tname in [
            ("timestamp", 1, F.TYPE_MESSAGE, ".google.protobuf.Timestamp"),
            ("level", 2, F.TYPE_ENUM, ".foxglove.Log.Level"),
            ("message", 3, F.TYPE_STRING, ""), ("name", 4, F.TYPE_STRING, ""),
            ("file", 5, F.TYPE_STRING, ""), ("line", 6, F.TYPE_FIXED32, ""),
        ]:
            msg.field.add(name=name, number=num, type=typ, label=F.LABEL_OPTIONAL,
                          type_name=tname or None, json_name=name)
        pool = descriptor_pool.DescriptorPool()
        pool.Add(ts)
        pool.Add(fp)
        cls = message_factory.GetMessageClass(pool.FindMessageTypeByName("foxglove.Log"))
        _foxglove = (cls, descriptor_pb2.FileDescriptorSet(file=[ts, fp]).SerializeToString())
    return _foxglove


def log_message(text: str, level: str, name: str, time_ns: int) -> bytes:
    """One serialized ``foxglove.Log`` record (``level``: DEBUG, INFO, WARN or ERROR)."""
    cls, _ = foxglove_log_schema()
    msg = cls(level=_LEVELS[level], message=text, name=name)
    msg.timestamp.FromNanoseconds(time_ns)
    return msg.SerializeToString()
