"""The MCAP sink: a run's zenoh traffic written to an MCAP file (``--mcap PATH``).

Why MCAP: one self-describing file that Foxglove, the ``mcap`` readers and rerun's MCAP
importer all decode, and that ``hsmc replay`` turns back into the exact zenoh traffic.
The file's layout (channels, metadata, schemas, crash safety) is :mod:`hsmc.mcap`'s.
"""

from __future__ import annotations

import json
import logging
import time
from typing import TYPE_CHECKING, Any

from .. import __version__, events
from ..mcap import foxglove
from ..mcap.channels import RUN_METADATA
from ..mcap.writer import McapWriter
from ..wire import JSON_ENCODING, encode_event, keys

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
        self._w.add_metadata(RUN_METADATA, {"hsmc_version": __version__, **(metadata or {})})
        self._closed = False
        self._times: tuple[int, int] | None = None

    def set_times(self, log_time_ns: int, publish_time_ns: int) -> None:
        """Offline (``hsmc learn --input``): what follows is written with the input
        message's log and publish times, not the wall clock (as ``ros2 bag`` keeps them)."""
        self._times = (int(log_time_ns), int(publish_time_ns))

    def _now(self) -> int:
        return time.time_ns() if self._times is None else self._times[0]

    def _pub(self) -> int:
        return 0 if self._times is None else self._times[1]

    def on_samples(self, agent: str, batch: SampleBatch, payload: bytes, encoding: str) -> None:  # noqa: D102
        self._w.write(keys.key(agent, keys.SAMPLES), payload, encoding, self._now(), self._pub())

    def on_truth(self, agent: str, truth: TruthBatch, payload: bytes, encoding: str) -> None:  # noqa: D102
        self._w.write(keys.key(agent, keys.TRUTH), payload, encoding, self._now(), self._pub())

    def on_estimates(  # noqa: D102
        self, agent: str, batch: SampleBatch, est: Estimate, payload: bytes, encoding: str
    ) -> None:
        self._w.write(keys.key(agent, keys.ESTIMATES), payload, encoding, self._now(),
                      self._pub())

    def on_event(self, agent: str, event: dict[str, Any]) -> None:  # noqa: D102
        now = self._now()
        # as the events travel on zenoh (JSON), so hsmc record and learn --mcap agree
        self._w.write(keys.key(agent, keys.EVENTS), encode_event(event, JSON_ENCODING),
                      JSON_ENCODING, now)
        kind = str(event.get("kind", "event"))
        text = kind + ": " + json.dumps({k: v for k, v in event.items() if k != "kind"},
                                        default=str)
        record = foxglove.log_message(text, events.level(event), f"hsmc/{agent}", now)
        self._w.write(keys.key(agent, keys.LOG), record, foxglove.FOXGLOVE_LOG, now,
                      schema=(foxglove.SCHEMA_NAME, foxglove.foxglove_log_schema()[1]),
                      derived=True)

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
