"""Writing MCAP recordings of zenoh traffic (the MCAP sink, ``hsmc record`` and the
simulator fixtures), laid out as :mod:`hsmc.mcap.channels` describes.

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

from .. import __version__
from ..wire.encodings import mcap_message_encoding
from ..wire.keys import MESSAGE_OF
from .channels import channel_metadata, json_schema, schema_data, schema_name_for, topic_of

__all__ = ["McapWriter"]

log = logging.getLogger(__name__)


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
        self._writer.start(profile=profile, library=f"hsmc {__version__}")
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
                data = schema[1] if schema else schema_data(name)
                self._schemas[name] = (
                    self._writer.register_schema(name, "protobuf", data) if data else 0
                )
            schema_id = self._schemas[name]
        msg_enc = mcap_message_encoding(encoding)
        if msg_enc == "protobuf" and not schema_id:
            msg_enc = encoding  # protobuf without a known schema: raw bytes
        if msg_enc == "json" and not schema_id:  # JSON channels of the contract: jsonschema
            jname = MESSAGE_OF.get(key.rstrip("/").rsplit("/", 1)[-1])
            jdata = json_schema(jname) if jname else None
            if jname and jdata:
                skey = f"{jname}#json"
                if skey not in self._schemas:
                    self._schemas[skey] = self._writer.register_schema(jname, "jsonschema",
                                                                       jdata)
                schema_id = self._schemas[skey]
        meta = channel_metadata(key, encoding, derived)
        ch = self._writer.register_channel(topic_of(key), msg_enc, schema_id, meta)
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
