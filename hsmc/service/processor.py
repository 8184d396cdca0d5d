"""The per-agent processing step -- decode, validate, learn, encode estimates, feed sinks --
with no zenoh in it, so the live service, ``hsmc learn --input FILE.mcap`` and tests run the
exact same code (and therefore produce identical estimates for identical sample streams).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import wire
from ..events import DROPPED, GAP, MALFORMED, RECLUSTER, REORDERED
from ..types import SampleBatch

__all__ = ["AgentProcessor", "Agents", "Result", "Counters"]

log = logging.getLogger(__name__)


@dataclass
class Counters:
    """Per-agent stream statistics, reported in the summary and on ``events``."""

    samples: int = 0  # learned
    batches: int = 0
    malformed: int = 0  # messages rejected by validation
    dropped: int = 0  # messages lost in the service's bounded queue
    gaps: int = 0  # seq jumps forward
    missing: int = 0  # seq numbers skipped by those jumps
    reordered: int = 0  # samples whose seq is not above the previous maximum
    skipped: int = 0  # samples already in a resumed checkpoint

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


@dataclass
class Result:
    """What one message produced: estimates to publish (None if the message was dropped)."""

    batch: SampleBatch | None
    est: Any = None
    payload: bytes = b""
    encoding: str = ""
    events: list[dict[str, Any]] = field(default_factory=list)


class AgentProcessor:
    """One agent's learner plus its stream bookkeeping (seq gaps/reordering, dimensions).

    ``sinks`` are called in stream order from the caller's thread. After ``resume`` the
    samples up to the checkpoint's last seq are skipped, so a restarted publisher can simply
    replay its stream and the learner continues exactly where it stopped.
    """

    def __init__(self, agent: str, learner: Any, sinks: Sequence[Any] = ()) -> None:
        self.agent = agent
        self.learner = learner
        self.sinks = list(sinks)
        self.counters = Counters()
        self.last_seq: int | None = None
        self.dims: tuple[int, int] | None = None
        self.skip_until: int | None = None

    # -- state carried by checkpoints ---------------------------------------------------
    def stream_state(self) -> dict[str, Any]:
        """JSON-able stream state saved next to the learner snapshot."""
        return {
            "last_seq": self.last_seq,
            "dims": list(self.dims) if self.dims else None,
            "counters": self.counters.as_dict(),
        }

    def restore_stream_state(self, state: dict[str, Any]) -> None:
        self.last_seq = state.get("last_seq")
        self.dims = tuple(state["dims"]) if state.get("dims") else None
        self.counters = Counters(**state.get("counters", {}))
        self.skip_until = self.last_seq

    # -- the step -----------------------------------------------------------------------
    def _event(self, kind: str, **fields: Any) -> dict[str, Any]:
        ev = {"kind": kind, "agent": self.agent, "sample": int(self.learner.n_samples), **fields}
        for s in self.sinks:
            s.on_event(self.agent, ev)
        return ev

    def reject(self, reason: str, nbytes: int) -> dict[str, Any]:
        """Count and report a malformed message."""
        self.counters.malformed += 1
        log.warning(
            "agent %s: dropped malformed message (%d bytes): %s", self.agent, nbytes, reason
        )
        return self._event(MALFORMED, reason=reason, bytes=nbytes, total=self.counters.malformed)

    def report_dropped(self, n_messages: int) -> dict[str, Any]:
        """Count and report messages the service's queue had to drop."""
        self.counters.dropped += n_messages
        log.warning("agent %s: queue full, dropped %d message(s)", self.agent, n_messages)
        return self._event(DROPPED, messages=n_messages, total=self.counters.dropped)

    def _check_seq(self, seq: np.ndarray, events: list[dict[str, Any]]) -> None:
        prev = np.empty(len(seq), dtype=np.int64)
        prev[0] = seq[0] - 1 if self.last_seq is None else self.last_seq
        # running maximum before each sample: a sample at or below it arrived out of order
        np.maximum.accumulate(np.concatenate([[prev[0]], seq[:-1]]), out=prev)
        reordered = int(np.count_nonzero(seq <= prev))
        jumps = seq - prev - 1
        gap_mask = jumps > 0
        if reordered:
            self.counters.reordered += reordered
            events.append(self._event(REORDERED, samples=reordered, seq=int(seq[0])))
        if gap_mask.any():
            self.counters.gaps += int(gap_mask.sum())
            missing = int(jumps[gap_mask].sum())
            self.counters.missing += missing
            events.append(self._event(GAP, missing=missing, seq=int(seq[gap_mask][0])))
        top = int(seq.max())
        self.last_seq = top if self.last_seq is None else max(self.last_seq, top)

    def process(self, payload: bytes, encoding: str) -> Result:
        """Handle one sample message. Never raises on bad input: it becomes an event."""
        try:
            batch = wire.decode_samples(payload, encoding)
            reply_enc = wire.reply_encoding(encoding, payload)
        except ValueError as exc:
            return Result(None, events=[self.reject(str(exc), len(payload))])
        dims = (batch.motor.shape[1], batch.sensor.shape[1])
        if self.dims is not None and dims != self.dims:
            reason = f"dimension change: motor/sensor {dims} after {self.dims}"
            return Result(None, events=[self.reject(reason, len(payload))])
        if self.skip_until is not None:
            keep = batch.seq > self.skip_until
            if not keep.all():
                self.counters.skipped += int((~keep).sum())
                if not keep.any():
                    return Result(None)
                batch = SampleBatch(
                    batch.seq[keep], batch.t[keep], batch.motor[keep], batch.sensor[keep]
                )
            self.skip_until = None
        try:
            est = self.learner.learn_many(batch.motor, batch.sensor)
        except ValueError as exc:  # the learner validates too and stays unchanged
            return Result(None, events=[self.reject(str(exc), len(payload))])
        self.dims = dims
        events: list[dict[str, Any]] = []
        self._check_seq(batch.seq, events)
        self.counters.samples += len(batch)
        self.counters.batches += 1
        out = wire.encode_estimates(batch, est, reply_enc)
        for s in self.sinks:
            s.on_samples(self.agent, batch, payload, encoding)
            s.on_estimates(self.agent, batch, est, out, reply_enc)
        for ev in self.learner.pop_events():
            ev = {**ev, "agent": self.agent}
            events.append(ev)
            for s in self.sinks:
                s.on_event(self.agent, ev)
                if ev.get("kind") == RECLUSTER:
                    s.on_recluster(self.agent, self.learner)
        return Result(batch, est, out, reply_enc, events)


class Agents:
    """The agents one learner process serves: a processor per agent, created with its
    learner on the agent's first sample message, the sinks they share, and the report.
    No zenoh: the live service and offline learning (``hsmc learn --input``) dispatch
    through the same object."""

    def __init__(self, learner_factory: Callable[[str], Any], sinks: Sequence[Any] = ()) -> None:
        self.learner_factory = learner_factory
        self.sinks = list(sinks)
        self.processors: dict[str, AgentProcessor] = {}

    def add(self, proc: AgentProcessor) -> None:
        """An agent restored from a checkpoint."""
        self.processors[proc.agent] = proc

    def get(self, agent: str) -> AgentProcessor:
        """The agent's processor, created (with a new learner) on first use."""
        proc = self.processors.get(agent)
        if proc is None:
            proc = self.processors[agent] = AgentProcessor(
                agent, self.learner_factory(agent), self.sinks
            )
            log.info("new agent %s", agent)
        return proc

    def truth(self, agent: str, payload: bytes, encoding: str) -> None:
        """Ground truth: decoded and handed to the sinks (never learned)."""
        try:
            truth = wire.decode_truth(payload, encoding)
        except ValueError as exc:
            log.warning("agent %s: bad truth message: %s", agent, exc)
            return
        for s in self.sinks:
            s.on_truth(agent, truth, payload, encoding)

    @property
    def n_samples(self) -> int:
        return sum(p.counters.samples for p in self.processors.values())

    def report(self, seconds: float) -> dict[str, Any]:
        """The run's report: samples learned, seconds, and per agent its stream counters
        and model summary."""
        return {
            "samples": self.n_samples,
            "seconds": round(max(seconds, 1e-9), 3),
            "agents": {
                a: {"stream": p.counters.as_dict(), "model": p.learner.summary()}
                for a, p in self.processors.items()
            },
        }
