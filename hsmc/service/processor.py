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
from ..events import DROPPED, END, EPISODE, GAP, MALFORMED, RECLUSTER, REORDERED
from ..types import SampleBatch

__all__ = ["AgentProcessor", "Agents", "Result", "Counters", "MAX_SEQ_JUMP", "MAX_AGENTS"]

log = logging.getLogger(__name__)

# A forward seq jump larger than this is not a gap but a new episode (the stream was
# renumbered): one sample can never move the resume point further than this.
MAX_SEQ_JUMP = 2**24
MAX_AGENTS = 256  # default cap on the agents one learner process serves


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
    episodes: int = 0  # stream restarts (seq back to its episode's start, or a huge jump)
    truth_malformed: int = 0  # truth messages rejected by validation
    unlearned: int = 0  # samples seen at shutdown (or reported by an end marker), not learned

    @classmethod
    def from_dict(cls, d: Any) -> Counters:
        """Counters from a checkpoint (ValueError naming the field when damaged)."""
        if not isinstance(d, dict):
            raise ValueError("stream counters: expected an object")
        out = cls()
        for k, v in d.items():
            if k not in out.__dict__:
                raise ValueError(f"stream counters: unknown field {k!r}")
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"stream counters: field {k!r} must be an integer >= 0")
            setattr(out, k, v)
        return out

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
    parts: list[bytes] = field(default_factory=list)  # the estimates, as published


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
        self.last_seq: int | None = None  # highest seq of the current episode
        self.episode_start: int | None = None  # first seq of the current episode
        self.dims: tuple[int, int] | None = None
        self.skip_until: int | None = None
        self.end_seq: int | None = None  # last seq announced by the publisher's end marker
        self._at: int | None = None  # the sample count events report (see ``learned``)

    # -- state carried by checkpoints ---------------------------------------------------
    def stream_state(self) -> dict[str, Any]:
        """JSON-able stream state saved next to the learner snapshot."""
        return {
            "last_seq": self.last_seq,
            "episode_start": self.episode_start,
            "dims": list(self.dims) if self.dims else None,
            "counters": self.counters.as_dict(),
        }

    def restore_stream_state(self, state: dict[str, Any]) -> None:
        """Restore ``stream_state()``; ValueError naming the field if it is damaged."""

        def seq_field(name: str) -> int | None:
            v = state.get(name)
            if v is None:
                return None
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= wire.SEQ_MAX:
                raise ValueError(f"stream state: {name!r} must be an integer in 0..2^53-1")
            return v

        last, start = seq_field("last_seq"), seq_field("episode_start")
        if start is not None and (last is None or start > last):
            raise ValueError("stream state: 'episode_start' is above 'last_seq'")
        dims = state.get("dims")
        if dims is not None and not (
            isinstance(dims, list) and len(dims) == 2
            and all(isinstance(d, int) and not isinstance(d, bool) and 1 <= d <= wire.MAX_DIM
                    for d in dims)
        ):
            raise ValueError(f"stream state: 'dims' must be two integers in 1..{wire.MAX_DIM}")
        self.counters = Counters.from_dict(state.get("counters", {}))
        self.last_seq, self.episode_start = last, start
        self.dims = tuple(dims) if dims else None  # type: ignore[assignment]
        self.skip_until = self.last_seq

    # -- the step -----------------------------------------------------------------------
    def _event(self, kind: str, **fields: Any) -> dict[str, Any]:
        at = self._at if self._at is not None else int(self.learner.n_samples)
        ev = {"kind": kind, "agent": self.agent, "sample": at, **fields}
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
        """Gaps, reorders and episodes of the samples just learned (the wire contract's
        rule): within an episode, a seq at or below the running maximum is reordered and a
        forward jump is a gap; a seq at or below the episode's first seq, or a forward jump
        beyond MAX_SEQ_JUMP, starts a new episode -- reported once, counting nothing lost."""
        pos, n = 0, len(seq)
        last, start = self.last_seq, self.episode_start
        if (n and last is not None and start is not None and int(seq[0]) == last + 1
                and (n == 1 or int(seq[-1]) - int(seq[0]) == n - 1 and bool(
                    (np.diff(seq) == 1).all()))):
            self.last_seq = int(seq[-1])  # the common case, in order: nothing to report
            return
        while pos < n:
            if self.last_seq is None or self.episode_start is None:
                if self.last_seq is not None:  # resumed from an old checkpoint
                    self.episode_start = min(int(seq[pos]), self.last_seq)
                else:
                    self.episode_start, self.last_seq = int(seq[pos]), int(seq[pos]) - 1
            rest = seq[pos:]
            prev = np.empty(len(rest), dtype=np.int64)
            np.maximum.accumulate(np.concatenate([[self.last_seq], rest[:-1]]), out=prev)
            np.maximum(prev, self.last_seq, out=prev)
            restart = (rest <= self.episode_start) & (prev >= self.episode_start)
            restart |= rest - prev > MAX_SEQ_JUMP
            cut = int(restart.argmax()) if restart.any() else len(rest)
            self._count_seq(rest[:cut], prev[:cut], events)
            if cut == len(rest):
                break
            first = int(rest[cut])
            self.close_stream()  # the previous episode's announced tail
            self.counters.episodes += 1
            events.append(self._event(EPISODE, seq=first, previous_last_seq=self.last_seq,
                                      total=self.counters.episodes))
            self.episode_start, self.last_seq = first, first - 1
            pos += cut

    def _count_seq(self, seq: np.ndarray, prev: np.ndarray, events: list[dict[str, Any]]) -> None:
        if not len(seq):
            return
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
        self.last_seq = max(int(self.last_seq), int(seq.max()))  # type: ignore[arg-type]

    def end_of_stream(self, last_seq: int) -> dict[str, Any]:
        """The publisher's end marker. It may overtake the last samples (another key), so
        the lost tail is counted when the stream is closed (:meth:`close_stream`: at
        shutdown, or when a new episode begins); the event says how far behind we are."""
        self.end_seq = last_seq
        behind = max(0, last_seq - self.last_seq) if self.last_seq is not None else None
        return self._event(END, last_seq=last_seq, behind=behind)

    def close_stream(self) -> int:
        """Count the samples the end marker announced and that never arrived (missing and
        unlearned); returns them."""
        end, self.end_seq = self.end_seq, None
        if end is None or self.last_seq is None:
            return 0
        lost = end - self.last_seq
        if not 0 < lost <= MAX_SEQ_JUMP:
            return 0
        self.counters.missing += lost
        self.counters.unlearned += lost
        self.counters.gaps += 1
        log.warning("agent %s: the stream ended at seq %d, %d sample(s) never arrived",
                    self.agent, end, lost)
        self._event(GAP, missing=lost, seq=end, tail=True)
        return lost

    def accept(self, batch: SampleBatch) -> SampleBatch | str | None:
        """The samples of a decoded message to learn (the replay of a resumed checkpoint
        skipped; None if nothing is left), or why the message must be rejected (dimension
        or motor-kind change; the caller rejects it)."""
        dims = (batch.motor.shape[1], batch.sensor.shape[1])
        if self.dims is not None and dims != self.dims:
            return f"dimension change: motor/sensor {dims} after {self.dims}"
        own = getattr(getattr(self.learner, "config", None), "motor", None)
        if batch.motor_kind and own is not None and batch.motor_kind != own:
            return (f"motor_kind {batch.motor_kind!r}, but this agent's learner models the "
                    f"motor as {own!r} (set by its first message or by --set motor=...); "
                    "start a new agent id to change it")
        mine = declared_channels(self.learner)
        if batch.change_channels and mine is not None and batch.change_channels != mine:
            return (f"change_channels {list(batch.change_channels)}, but this agent's learner "
                    f"uses {list(mine)} (set by its first message or by --set "
                    "change_channels=...); start a new agent id to change them")
        if self.skip_until is not None:
            # the replay of what the checkpoint holds is skipped; a seq below the episode's
            # start is a new episode, learned
            keep = batch.seq > self.skip_until
            if self.episode_start is not None:
                keep |= batch.seq < self.episode_start
            if not keep.all():
                self.counters.skipped += int((~keep).sum())
                if not keep.any():
                    return None
                batch = SampleBatch(
                    batch.seq[keep], batch.t[keep], batch.motor[keep], batch.sensor[keep]
                )
            self.skip_until = None
        return batch

    def process(self, payload: bytes, encoding: str) -> Result:
        """Handle one sample message. Never raises on bad input: it becomes an event."""
        try:
            batch = wire.decode_samples(payload, encoding)
            reply_enc = wire.reply_encoding(encoding, payload)
        except ValueError as exc:
            return Result(None, events=[self.reject(str(exc), len(payload))])
        got = self.accept(batch)
        if got is None:
            return Result(None)
        if isinstance(got, str):
            return Result(None, events=[self.reject(got, len(payload))])
        try:
            est = self.learner.learn_many(got.motor, got.sensor)
        except ValueError as exc:  # the learner validates too and stays unchanged
            return Result(None, events=[self.reject(str(exc), len(payload))])
        return self.learned(got, est, payload, encoding, reply_enc, self.learner.pop_events())

    def learned(self, batch: SampleBatch, est: Any, payload: bytes, encoding: str,
                reply_enc: str, learner_events: list[dict[str, Any]],
                at_sample: int | None = None) -> Result:
        """Bookkeeping, encoding and sinks for samples just learned; ``learner_events``
        are the learner's events to report with this message; ``at_sample``, the
        learner's sample count just after this message when it learned more since (a
        group of messages in one call: the stream events then say what one call per
        message would have said)."""
        self._at = at_sample
        try:
            return self._learned(batch, est, payload, encoding, reply_enc, learner_events)
        finally:
            self._at = None

    def _learned(self, batch: SampleBatch, est: Any, payload: bytes, encoding: str,
                 reply_enc: str, learner_events: list[dict[str, Any]]) -> Result:
        self.dims = (batch.motor.shape[1], batch.sensor.shape[1])
        events: list[dict[str, Any]] = []
        self._check_seq(batch.seq, events)
        self.counters.samples += len(batch)
        self.counters.batches += 1
        parts = wire.encode_estimate_parts(batch, est, reply_enc)
        for s in self.sinks:
            s.on_samples(self.agent, batch, payload, encoding)
            for sub, sub_est, out in parts:
                s.on_estimates(self.agent, sub, sub_est, out, reply_enc)
        for ev in learner_events:
            ev = {**ev, "agent": self.agent}
            events.append(ev)
            for s in self.sinks:
                s.on_event(self.agent, ev)
                if ev.get("kind") == RECLUSTER:
                    s.on_recluster(self.agent, self.learner)
        payloads = [p[2] for p in parts]
        return Result(batch, est, payloads[0], reply_enc, events, payloads)


def declared_channels(learner: Any) -> tuple[int, ...] | None:
    """The change channels the learner uses (None: a learner without a config)."""
    cfg = getattr(learner, "config", None)
    return None if cfg is None else tuple(getattr(cfg, "change_channels", ()))


def _declared(learner: Any, motor_kind: str, change_channels: tuple[int, ...] = ()) -> Any:
    """The new learner, rebuilt with the motor kind and change channels its publisher
    declared (the factory's config otherwise)."""
    cfg = getattr(learner, "config", None)
    if cfg is None or learner.n_samples:
        return learner
    changes: dict[str, Any] = {}
    if motor_kind and cfg.motor != motor_kind:
        changes["motor"] = motor_kind
    if change_channels and tuple(cfg.change_channels) != tuple(change_channels):
        changes["change_channels"] = tuple(change_channels)
    if not changes:
        return learner
    return type(learner)(cfg.replace(**changes), executor=learner.executor,
                         job_map=getattr(learner, "job_map", None))


class Agents:
    """The agents one learner process serves: a processor per agent, created with its
    learner on the agent's first sample message, the sinks they share, and the report.
    No zenoh: the live service and offline learning (``hsmc learn --input``) dispatch
    through the same object."""

    def __init__(
        self,
        learner_factory: Callable[[str], Any],
        sinks: Sequence[Any] = (),
        max_agents: int = MAX_AGENTS,
    ) -> None:
        self.learner_factory = learner_factory
        self.sinks = list(sinks)
        self.max_agents = max_agents
        self.refused: dict[str, int] = {}  # agent -> sample messages refused (over the cap)
        self.orphan_malformed: dict[str, int] = {}  # malformed first messages: no agent made
        self.processors: dict[str, AgentProcessor] = {}
        self.orphan_truth_malformed: dict[str, int] = {}

    def add(self, proc: AgentProcessor) -> None:
        """An agent restored from a checkpoint."""
        self.processors[proc.agent] = proc

    def get(self, agent: str, motor_kind: str = "",
            change_channels: tuple[int, ...] = ()) -> AgentProcessor:
        """The agent's processor, created (with a new learner) on first use; a
        ``motor_kind`` and ``change_channels`` declared by the first message set the new
        learner's ``LearnerConfig.motor`` and ``change_channels``."""
        proc = self.processors.get(agent)
        if proc is None:
            learner = _declared(self.learner_factory(agent), motor_kind, change_channels)
            proc = self.processors[agent] = AgentProcessor(agent, learner, self.sinks)
            said = [f"motor: {motor_kind}"] if motor_kind else []
            said += [f"change channels: {list(change_channels)}"] if change_channels else []
            log.info("new agent %s%s", agent, f" ({', '.join(said)}, declared)" if said else "")
        return proc

    def admit(self, agent: str, payload: bytes, encoding: str) -> AgentProcessor | None:
        """The processor for a sample message of ``agent``; a new agent is created only by
        a valid message and only below ``max_agents`` (otherwise the message is counted --
        ``refused`` or malformed -- and None returned)."""
        proc = self.processors.get(agent)
        if proc is not None:
            return proc
        try:
            first = wire.decode_samples(payload, encoding)
        except ValueError as exc:
            n = self.orphan_malformed[agent] = self.orphan_malformed.get(agent, 0) + 1
            if n == 1 or n % 1000 == 0:
                log.warning("agent %s (not created): malformed message (%d so far): %s",
                            agent, n, exc)
            return None
        if len(self.processors) >= self.max_agents:
            n = self.refused[agent] = self.refused.get(agent, 0) + 1
            if n == 1:
                log.warning("agent %s refused: already serving --max-agents %d agents; run "
                            "another learner (e.g. --agents PATTERN) or raise --max-agents",
                            agent, self.max_agents)
            return None
        return self.get(agent, first.motor_kind, first.change_channels)

    def truth(self, agent: str, payload: bytes, encoding: str) -> dict[str, Any] | None:
        """Ground truth: decoded and handed to the sinks (never learned). A bad truth
        message is counted (``truth_malformed``) and reported like a bad sample; returns
        that event (None when the truth was good)."""
        try:
            truth = wire.decode_truth(payload, encoding)
        except ValueError as exc:
            proc = self.processors.get(agent)
            if proc is None:  # no agent is created by a bad message
                self.orphan_truth_malformed[agent] = self.orphan_truth_malformed.get(agent, 0) + 1
                n = self.orphan_truth_malformed[agent]
            else:
                proc.counters.truth_malformed += 1
                n = proc.counters.truth_malformed
            if n == 1 or n % 1000 == 0:
                log.warning("agent %s: bad truth message (%d so far): %s", agent, n, exc)
            if proc is None:
                return None
            ev = {"kind": MALFORMED, "agent": agent, "sample": int(proc.learner.n_samples),
                  "channel": "truth", "reason": str(exc), "bytes": len(payload),
                  "total": n}
            for s in self.sinks:
                s.on_event(agent, ev)
            return ev
        for s in self.sinks:
            s.on_truth(agent, truth, payload, encoding)
        return None

    @property
    def n_samples(self) -> int:
        return sum(p.counters.samples for p in self.processors.values())

    def report(self, seconds: float) -> dict[str, Any]:
        """The run's report: samples learned, seconds, and per agent its stream counters
        and model summary."""
        out: dict[str, Any] = {
            "samples": self.n_samples,
            "seconds": round(max(seconds, 1e-9), 3),
            "agents": {
                a: {"stream": p.counters.as_dict(), "model": p.learner.summary()}
                for a, p in self.processors.items()
            },
        }
        if self.refused:
            out["refused"] = {"agents": len(self.refused), "messages": sum(self.refused.values()),
                              "max_agents": self.max_agents}
        if self.orphan_malformed:
            out["malformed_without_agent"] = dict(sorted(self.orphan_malformed.items())[:100])
        if self.orphan_truth_malformed:
            out["truth_malformed_without_agent"] = dict(self.orphan_truth_malformed)
        return out
