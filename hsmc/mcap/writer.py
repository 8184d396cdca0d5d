"""Writing MCAP recordings of zenoh traffic (used by the MCAP sink, ``hsmc record`` and the
simulator fixtures).

Why MCAP: one self-describing file that Foxglove, the ``mcap`` readers and rerun's MCAP
importer all decode, and that ``hsmc replay`` turns back into the exact zenoh traffic.
So each channel is one zenoh key (topic = ``/`` + key), carries the zenoh key and encoding
in its metadata, and protobuf channels embed the schema (a ``FileDescriptorSet``).

Crash safety: chunks are zstd-compressed and closed (``Writer.flush``) about once a
second, so a SIGKILLed writer loses at most the last second; ``hsmc mcap recover``
rebuilds an index-less file from its complete chunks.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from typing import IO, Any

__all__ = ["McapWriter", "mcap_encoding", "schema_name_for", "hsmc_version", "foxglove_log_schema"]

log = logging.getLogger(__name__)


def hsmc_version() -> str:
    """The package version (works also when ``hsmc`` resolves as a namespace package)."""
    try:
        from .. import __version__

        return str(__version__)
    except ImportError:
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version("hsmc")
        except PackageNotFoundError:
            return "unknown"

# last key segment -> protobuf message of the wire contract
SCHEMA_BY_SUFFIX = {
    "samples": "hsmc.SampleBatch",
    "truth": "hsmc.TruthBatch",
    "estimates": "hsmc.EstimateBatch",
    "events": "hsmc.Event",
}
META_KEY = "zenoh_key"
META_ENCODING = "zenoh_encoding"
META_DERIVED = "hsmc_derived"  # channel written for viewers only, not replayed
FOXGLOVE_LOG = "application/protobuf;foxglove.Log"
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


def mcap_encoding(zenoh_encoding: str) -> str:
    """The MCAP message encoding for a zenoh encoding string (``application/protobuf;X``
    -> ``protobuf``, JSON -> ``json``, anything else kept verbatim)."""
    base = zenoh_encoding.split(";", 1)[0].strip().lower()
    if base in ("application/protobuf", "protobuf"):
        return "protobuf"
    if base in ("application/json", "text/json", "json"):
        return "json"
    return zenoh_encoding


def schema_name_for(key: str, zenoh_encoding: str) -> str | None:
    """The protobuf full name of a protobuf channel: the encoding's schema suffix if it has
    one, else the wire contract's message for the key's last segment."""
    if mcap_encoding(zenoh_encoding) != "protobuf":
        return None
    if ";" in zenoh_encoding:
        name = zenoh_encoding.split(";", 1)[1].strip()
        if name:
            return name
    return SCHEMA_BY_SUFFIX.get(key.rstrip("/").rsplit("/", 1)[-1])


def _schema_data(full_name: str) -> bytes | None:
    try:
        from ..wire import file_descriptor_set

        return file_descriptor_set(full_name)
    except (ImportError, ValueError, KeyError):
        return None


class McapWriter:
    """Thread-safe MCAP writer keyed by (zenoh key, encoding): registers schemas and
    channels on first use, flushes a chunk every ``flush_every`` seconds (``None``: only
    at the 1 MiB chunk size, which makes the bytes reproducible for generated fixtures)."""

    def __init__(
        self, path: str, *, flush_every: float | None = 1.0, profile: str = "hsmc"
    ) -> None:
        from mcap.writer import CompressionType, Writer

        self.path = path
        self._file: IO[bytes] = open(path, "wb")  # noqa: SIM115 (closed in finish)
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile=profile, library=f"hsmc {hsmc_version()}")
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self._seq: dict[int, int] = {}
        self._lock = threading.Lock()
        self._flush_every = flush_every
        self._last_flush = time.monotonic()
        self._finished = False
        self._dirty = False
        self.count = 0
        # a quiet stream must still reach disk within about a second
        self._stop = threading.Event()
        if flush_every is not None:
            threading.Thread(target=self._flush_loop, name="mcap-flush", daemon=True).start()

    def _flush_loop(self) -> None:
        while not self._stop.wait(self._flush_every or 1.0):
            with self._lock:
                if self._dirty and not self._finished:
                    self._writer.flush()
                    self._dirty = False
                    self._last_flush = time.monotonic()

    def add_metadata(self, name: str, data: dict[str, Any]) -> None:
        """A metadata record; values that are not strings are stored as JSON."""
        flat = {k: v if isinstance(v, str) else json.dumps(v, default=str) for k, v in data.items()}
        with self._lock:
            self._writer.add_metadata(name, flat)

    def _channel(self, key: str, encoding: str, schema: tuple[str, bytes] | None,
                 derived: bool) -> int:
        ch = self._channels.get((key, encoding))
        if ch is not None:
            return ch
        schema_id = 0
        name = schema[0] if schema else schema_name_for(key, encoding)
        if name is not None:
            if name not in self._schemas:
                data = schema[1] if schema else _schema_data(name)
                self._schemas[name] = (
                    self._writer.register_schema(name, "protobuf", data) if data else 0
                )
            schema_id = self._schemas[name]
        msg_enc = mcap_encoding(encoding)
        if msg_enc == "protobuf" and not schema_id:
            msg_enc = encoding  # protobuf without a known schema: raw bytes
        meta = {META_KEY: key, META_ENCODING: encoding}
        if derived:
            meta[META_DERIVED] = "true"
        ch = self._writer.register_channel("/" + key.lstrip("/"), msg_enc, schema_id, meta)
        self._channels[(key, encoding)] = ch
        return ch

    def write(
        self,
        key: str,
        payload: bytes,
        encoding: str,
        log_time_ns: int,
        publish_time_ns: int = 0,
        *,
        schema: tuple[str, bytes] | None = None,
        derived: bool = False,
    ) -> None:
        """Append one message (``publish_time_ns`` defaults to the log time). ``schema``
        (name, FileDescriptorSet) overrides the wire-contract lookup; ``derived`` marks a
        channel that never travelled on zenoh (replay skips it)."""
        with self._lock:
            if self._finished:
                return
            ch = self._channel(key, encoding, schema, derived)
            seq = self._seq.get(ch, 0)
            self._seq[ch] = seq + 1
            self._writer.add_message(
                ch, int(log_time_ns), bytes(payload), int(publish_time_ns or log_time_ns), seq
            )
            self.count += 1
            self._dirty = True
            now = time.monotonic()
            if self._flush_every is not None and now - self._last_flush >= self._flush_every:
                self._writer.flush()
                self._dirty = False
                self._last_flush = now

    def flush(self) -> None:
        """Close the open chunk so it survives a crash."""
        with self._lock:
            if not self._finished:
                self._writer.flush()
                self._dirty = False
                self._last_flush = time.monotonic()

    def finish(self) -> None:
        """Write the summary and close the file (idempotent)."""
        self._stop.set()
        with self._lock:
            if self._finished:
                return
            self._finished = True
            try:
                self._writer.finish()
            finally:
                self._file.close()
