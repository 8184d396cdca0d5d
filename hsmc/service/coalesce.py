"""Several queued messages of one agent learned in one ``learn_many`` call, and agents that
wait for their re-clustering without stalling the others.

Why: a learner process serving a fleet receives many small messages (100 agents x 100 Hz
of single samples is 10 000 messages a second); each ``learn_many`` call has a fixed cost
that dominates a one-sample call, so when messages of an agent queue up (the service fell
behind) they are learned together, which bounds the backlog instead of letting it grow.
And a re-clustering takes effect at a fixed transition count (that is what makes the
estimates independent of timing); an agent whose next samples reach that count before its
job is finished must wait, but the other agents need not wait with it.

Estimates stay those of one call per message, byte for byte: the learner is
batch-invariant, and a group is cut wherever a partition could take effect inside it (a
new partition changes the context ids an estimate lists), so every message's slice of the
group's estimates is what its own call would have returned (``tests/service``).
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from .. import wire
from ..types import SampleBatch
from .processor import AgentProcessor, Result, declared_channels

GROUP_SAMPLES = 4096  # at most this many samples per call: the other agents wait meanwhile

__all__ = ["job_running", "job_blocks", "apply_free", "rows_of", "process_many"]


def job_blocks(learner: Any, n: int) -> bool:
    """Whether learning ``n`` more samples could reach the transition count where a
    pending re-clustering takes effect while its job is still running (the call would
    wait for it). A sample adds at most one transition, so this errs on waiting."""
    if not job_running(learner):  # none, an inline job's result, or a finished one
        return False
    return _reach(learner, n) >= learner.pending["apply_at"]


def job_running(learner: Any) -> bool:
    """Whether the learner has a re-clustering job that is not finished."""
    pend = getattr(learner, "pending", None)
    done = getattr(pend.get("future"), "done", None) if pend else None
    return done is not None and not done()


def apply_free(learner: Any, n: int) -> bool:
    """Whether ``n`` more samples surely put no new partition in effect: none pending can
    be reached, no trigger (the earliest a triggered job can apply is one transition
    after it), and no job of a change detected among them (see :func:`_change_soonest`).
    Unknown learners are never grouped."""
    if not hasattr(learner, "pending") or not hasattr(learner, "earliest_trigger"):
        return False
    pend = learner.pending
    limit = pend["apply_at"] if pend else learner.earliest_trigger + 1
    return _reach(learner, n) < min(limit, _change_soonest(learner))


def _change_soonest(learner: Any) -> int:
    """The soonest transition count at which the job of a change not yet detected can
    take effect: the detection is at least one transition on, its job (or the look at
    the memory that can trigger one) at least ``min(change_delay, recall_delay)`` later,
    and it applies at least one transition after that. While the detector does not watch
    (``Learner.watching``: e.g. a job is pending or a change already waits for its job,
    bounded by ``apply_at`` and ``earliest_trigger``) there is none. A learner that does
    not say whether it watches gets 0: it is never grouped."""
    watching = getattr(learner, "watching", None)
    if watching is None:
        return 0
    if not watching:
        return 2**62
    cfg = learner.config
    delays = [cfg.change_delay] + ([cfg.recall_delay] if cfg.recall_delay else [])
    return learner.n_transitions + 1 + min(delays) + 1


def _reach(learner: Any, n: int) -> int:
    """The most transitions the learner can count after ``n`` more samples: each adds at
    most one, and so does each warm-up sample it still holds (they become transitions
    together when the warm-up ends)."""
    return learner.n_transitions + getattr(learner, "buffered_samples", 0) + n


def rows_of(est: Any, a: int, b: int, n: int) -> Any:
    """Rows ``a:b`` of estimates of ``n`` samples (every per-sample array sliced, the
    context ids kept)."""
    if dataclasses.is_dataclass(est):  # the learner's Estimate: built, not copied
        return type(est)(**{k: v[a:b] if k != "context_ids" and isinstance(v, np.ndarray)
                            and len(v) == n else v for k, v in vars(est).items()})
    out = copy.copy(est)
    for name, value in vars(est).items():
        if name != "context_ids" and isinstance(value, np.ndarray) and len(value) == n:
            object.__setattr__(out, name, value[a:b])
    return out


Group = list[tuple[SampleBatch, bytes, str, str]]  # (samples, payload, encoding, reply)


def _learn(proc: AgentProcessor, group: Group, out: list[Result]) -> None:
    """One ``learn_many`` for the group; per message bookkeeping and encoding. If the
    learner refuses the group (it validates and stays unchanged) each message is learned
    alone, so exactly the offending ones are rejected."""
    lr = proc.learner
    if len(group) > 1:
        motor = np.concatenate([g[0].motor for g in group])
        sensor = np.concatenate([g[0].sensor for g in group])
        n0 = int(lr.n_samples)
        try:
            est = lr.learn_many(motor, sensor)
        except ValueError:
            est = None
        if est is not None:
            events, n, a = lr.pop_events(), len(motor), 0
            for i, (batch, payload, enc, reply) in enumerate(group):
                b = a + len(batch)
                last = i == len(group) - 1
                k = 0  # the learner's events up to this message's end are its own
                while k < len(events) and (last or events[k].get("sample", n0 + n) <= n0 + b):
                    k += 1
                mine, events = events[:k], events[k:]
                out.append(proc.learned(batch, rows_of(est, a, b, n), payload, enc, reply,
                                        mine, at_sample=n0 + b))
                a = b
            return
    for batch, payload, enc, reply in group:
        try:
            est = lr.learn_many(batch.motor, batch.sensor)
        except ValueError as exc:
            out.append(Result(None, events=[proc.reject(str(exc), len(payload))]))
            continue
        out.append(proc.learned(batch, est, payload, enc, reply, lr.pop_events()))


def process_many(proc: AgentProcessor, messages: Sequence[tuple[bytes, str]],
                 wait: bool = True) -> tuple[list[Result], int]:
    """Learn an agent's queued messages, in order, with as few ``learn_many`` calls as
    keep the estimates exact; one Result per message handled, equal to what
    ``proc.process`` would have returned message by message. With ``wait=False`` it stops
    before a message that would wait for an unfinished re-clustering job; returns the
    Results and how many messages (a prefix) were handled."""
    out: list[Result] = []
    group: Group = []
    n = 0

    def flush() -> None:  # before anything that reads the learner's state
        nonlocal group, n
        if group:
            _learn(proc, group, out)
        group, n = [], 0

    for i, (payload, encoding) in enumerate(messages):
        try:
            batch = wire.decode_samples(payload, encoding)
            reply = wire.reply_encoding(encoding, payload)
        except ValueError as exc:
            flush()
            out.append(Result(None, events=[proc.reject(str(exc), len(payload))]))
            continue
        if group and (n + len(batch) > GROUP_SAMPLES
                      or not apply_free(proc.learner, n + len(batch))):
            flush()
        if not wait and job_blocks(proc.learner, n + len(batch)):
            flush()
            return out, i
        if proc.dims is None or not _plain(proc, batch):
            flush()  # a new agent's first message, or one that may be refused: alone
        got = proc.accept(batch)
        if got is None:
            out.append(Result(None))
        elif isinstance(got, str):
            out.append(Result(None, events=[proc.reject(got, len(payload))]))
        else:
            group.append((got, payload, encoding, reply))
            n += len(got)
            if proc.dims is None:  # its dimensions are set by learning it
                flush()
    flush()
    return out, len(messages)


def _plain(proc: AgentProcessor, batch: SampleBatch) -> bool:
    """The message is accepted as it is (same dimensions, no replay to skip, the motor kind
    unsaid or the learner's): grouping it cannot move an event."""
    dims = (batch.motor.shape[1], batch.sensor.shape[1])
    own = getattr(getattr(proc.learner, "config", None), "motor", None)
    return (dims == proc.dims and proc.skip_until is None
            and (not batch.motor_kind or batch.motor_kind == own)
            and (not batch.change_channels
                 or batch.change_channels == declared_channels(proc.learner)))
