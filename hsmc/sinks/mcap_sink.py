"""The MCAP sink: a run's zenoh traffic written to an MCAP file (``--mcap PATH``).

Why MCAP: one self-describing file that Foxglove, the ``mcap`` readers and rerun's MCAP
importer all decode, and that ``hsmc replay`` turns back into the exact zenoh traffic.
The file conventions (channels, metadata, schemas, crash safety) are in :mod:`hsmc.mcap`.
"""

from __future__ import annotations

import json
import logging
import time
from typing import TYPE_CHECKING, Any

from ..mcap.writer import _LEVELS, FOXGLOVE_LOG, McapWriter, foxglove_log_schema, hsmc_version

if TYPE_CHECKING:
    from ..core.learner import Estimate, Learner
    from ..types import SampleBatch, TruthBatch

__all__ = ["McapSink"]

log = logging.getLogger(__name__)


class McapSink:
    """A :class:`~hsmc.sinks.base.Sink` writing the run's zenoh traffic to MCAP.

    Samples, truth and estimates are stored as the payloads that travelled (so replay is
    byte-exact); events, which reach a sink as dicts, are encoded as ``hsmc.Event``.
    ``metadata`` (config, seed, scenario, ...) goes into a ``hsmc.run`` metadata record.
    """

    def __init__(self, path: str, metadata: dict[str, Any] | None = None) -> None:
        self._w = McapWriter(path)
        self._w.add_metadata("hsmc.run", {"hsmc_version": hsmc_version(), **(metadata or {})})
        self._closed = False

    def _now(self) -> int:
        return time.time_ns()

    def on_samples(self, agent: str, batch: SampleBatch, payload: bytes, encoding: str) -> None:  # noqa: D102
        self._w.write(f"hsmc/{agent}/samples", payload, encoding, self._now())

    def on_truth(self, agent: str, truth: TruthBatch, payload: bytes, encoding: str) -> None:  # noqa: D102
        self._w.write(f"hsmc/{agent}/truth", payload, encoding, self._now())

    def on_estimates(  # noqa: D102
        self, agent: str, batch: SampleBatch, est: Estimate, payload: bytes, encoding: str
    ) -> None:
        self._w.write(f"hsmc/{agent}/estimates", payload, encoding, self._now())

    def on_event(self, agent: str, event: dict[str, Any]) -> None:  # noqa: D102
        try:
            from ..wire import EVENT_PROTOBUF, encode_event

            payload, enc = encode_event(event, EVENT_PROTOBUF), EVENT_PROTOBUF
        except ImportError:
            payload, enc = json.dumps(event, default=str).encode(), "application/json"
        now = self._now()
        self._w.write(f"hsmc/{agent}/events", payload, enc, now)
        try:
            cls, fds = foxglove_log_schema()
        except ImportError:
            return
        kind = str(event.get("kind", "event"))
        warn = any(w in kind for w in ("drop", "malformed", "reject", "gap", "error"))
        text = kind + ": " + json.dumps({k: v for k, v in event.items() if k != "kind"},
                                        default=str)
        msg = cls(level=_LEVELS["WARN" if warn else "INFO"], message=text, name=f"hsmc/{agent}")
        msg.timestamp.FromNanoseconds(now)
        self._w.write(f"hsmc/{agent}/log", msg.SerializeToString(), FOXGLOVE_LOG, now,
                      schema=("foxglove.Log", fds), derived=True)

    def on_recluster(self, agent: str, learner: Learner) -> None:  # noqa: D102
        self._w.flush()

    def flush(self) -> None:
        """Close the open chunk (also done automatically about once a second)."""
        self._w.flush()

    def close(self) -> None:  # noqa: D102
        if not self._closed:
            self._closed = True
            self._w.finish()
            log.info("wrote %d messages to %s", self._w.count, self._w.path)
