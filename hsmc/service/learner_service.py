"""The learner service on a zenoh session: one learner per agent, created on its first sample.

Threading, and why: zenoh delivers samples on its own callback thread; the callback only
copies the payload into a bounded queue (or counts a drop when the queue is full) so that
zenoh's routing never waits on learning. All learning, publishing, query answering and
checkpointing happen on the thread calling ``run`` -- the learners are never shared between
threads, and a stop request (SIGINT/SIGTERM) is handled between two batches.

Each pass of the loop takes what is queued (up to ``PASS_MESSAGES``) and learns an agent's
consecutive sample messages in one call (:mod:`.coalesce`; the estimates are those of one
call per message): a service that falls behind catches up instead of falling further
behind. An agent whose next samples would reach a re-clustering that is still running
holds its messages until the job is done, so one agent's deadline does not stall the
others (their jobs share the executor, ``--recluster-workers``).
"""

from __future__ import annotations

import json
import logging
import os
import queue
import socket
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

from .. import wire
from ..events import ERROR
from .checkpoint import Checkpointer, load_checkpoint
from .coalesce import job_running, process_many
from .processor import MAX_SEQ_JUMP, AgentProcessor, Agents
from .zconfig import StopFlag

__all__ = ["LearnerService", "agent_of"]

log = logging.getLogger(__name__)

QUEUE_BYTES = 256 * 1024 * 1024  # payload bytes the queue may hold (besides its length)
OVERSIZE = "hsmc/oversize"  # internal marker: payload too large, not copied
MATCH_WAIT = 0.5  # seconds a new agent's publisher waits to learn about subscribers
LINGER_SECONDS = 0.3  # before closing publishers, for queued messages to leave
DRAIN_SECONDS = 1.5  # at shutdown, queued messages are still learned for at most this long
CHECKPOINT_BUDGET = 0.05  # seconds of snapshot writing per pass of the receive loop
SHUTDOWN_CHECKPOINT_BUDGET = 3.0  # seconds of snapshot writing at shutdown (Ctrl-C <= 5 s)
PASS_MESSAGES = 4096  # queued messages taken per pass of the loop (grouped per agent)
HOLD_MESSAGES = 4096  # an agent waiting for its re-clustering holds at most this many ...
HOLD_BYTES = 64 * 1024 * 1024  # ... and all waiting agents this many payload bytes
HELD_POLL = 0.002  # seconds between looks at the jobs of waiting agents


def agent_of(key: str, suffix: str) -> str:
    """``hsmc/<agent>/<suffix>`` -> ``<agent>``."""
    return key[len("hsmc/") : -(len(suffix) + 1)]


class LearnerService:
    """Subscribe to ``hsmc/<pattern>/samples``, publish estimates and events, answer model
    queries, hold liveliness tokens, checkpoint; see ``run``."""

    def __init__(
        self,
        session: Any,
        learner_factory: Callable[[str], Any],
        learner_loader: Callable[[str], Any] | None = None,
        *,
        pattern: str = "*",
        sinks: Sequence[Any] = (),
        queue_size: int = 1024,
        queue_block: float = 1.0,
        checkpoint: str | None = None,
        checkpoint_every: float = 30.0,
        resume: bool = False,
        record_truth: bool = False,
        name: str | None = None,
        resume_if_present: bool = False,
        max_agents: int | None = None,
    ) -> None:
        self.session = session
        self.learner_loader = learner_loader
        self.pattern = pattern
        from .processor import MAX_AGENTS

        self.agents = Agents(learner_factory, sinks, max_agents or MAX_AGENTS)
        self.resume_if_present = resume_if_present
        self.sinks = self.agents.sinks
        self.checkpoint = checkpoint
        self.queue_block = queue_block
        self.checkpoint_every = checkpoint_every
        self.record_truth = record_truth
        self.name = name or f"{socket.gethostname()}-{os.getpid()}"
        self.failed: set[str] = set()  # agents whose learner raised unexpectedly
        self._q: queue.Queue[tuple[str, str, bytes, str]] = queue.Queue(maxsize=queue_size)
        self._drops: dict[str, int] = {}
        # agent -> its messages, in order, held while it waits for its re-clustering job
        self._held: dict[str, list[tuple[str, str, bytes, str]]] = {}
        self._held_bytes = 0
        self._drops_lock = threading.Lock()
        self._qbytes = 0  # payload bytes queued, guarded by _drops_lock
        self._pubs: dict[str, tuple[Any, Any, Any]] = {}  # agent -> (estimates, events, token)
        self._entities: list[Any] = []
        self._subs: list[Any] = []
        self.started = time.monotonic()
        self.last_message = 0.0
        self._ckpt: Checkpointer | None = None  # incremental checkpoints, made on first save
        if resume:
            self._resume()

    # -- setup ---------------------------------------------------------------------------
    def _resume(self) -> None:
        if not self.checkpoint or self.learner_loader is None:
            raise ValueError("--resume needs --checkpoint")
        try:
            entries = load_checkpoint(self.checkpoint)
        except ValueError as exc:
            if "no checkpoint" in str(exc) and self.resume_if_present:
                log.warning("%s; starting fresh (--resume-if-present)", exc)
                return
            if "no checkpoint" in str(exc):
                raise ValueError(f"{exc}: nothing to resume (check the path, or use "
                                 "--resume-if-present to start fresh when it is absent)") from None
            raise
        for agent, (path, state) in entries.items():
            try:
                learner = self.learner_loader(path)
            except Exception as exc:  # damaged snapshot: a clear error, not a traceback
                raise ValueError(f"cannot resume agent {agent!r} from {path}: {exc}") from None
            proc = AgentProcessor(agent, learner, self.sinks)
            try:
                proc.restore_stream_state(state)
            except ValueError as exc:
                raise ValueError(f"cannot resume agent {agent!r}: {exc}") from None
            self.agents.add(proc)
            self._resumed_entry(agent, state, proc.learner.n_samples)
            log.info(
                "resumed agent %s at %d samples (last seq %s)",
                agent,
                proc.learner.n_samples,
                proc.last_seq,
            )

    def _resumed_entry(self, agent: str, entry: dict[str, Any], n_samples: int) -> None:
        """The checkpoint we resumed from is the incremental checkpointer's starting index
        (an agent that learns nothing new is not written again, and its old file is
        replaced, not left behind, when it is)."""
        if self._ckpt is None:
            self._ckpt = Checkpointer(self.checkpoint)
        self._ckpt.entries[agent] = dict(entry)
        self._ckpt.saved[agent] = n_samples
        gen = str(entry.get("learner", "")).rsplit(".", 2)
        if len(gen) == 3 and gen[1].isdigit():
            self._ckpt.generation = max(self._ckpt.generation, int(gen[1]))

    def start(self) -> None:
        """Declare the subscriber(s), the model queryable and the liveliness token."""
        import numpy as np
        import zenoh

        from ..core import contexts, estimate, recursion

        # load the compiled kernels now, not while the first samples queue up behind them
        contexts.load_kernels()  # the job's and the recursions (it runs in a thread here)
        idx = np.zeros(1, dtype=np.int64)
        recursion.filter_chain(np.ones((1, 1, 2)), np.ones((1, 2)), np.full(2, 0.5), 0.1, idx,
                               idx, np.full(2, 0.5))
        estimate.assemble(idx, np.ones(1, dtype=bool), [(idx, np.ones((1, 1)))], np.zeros(1),
                          idx, [np.zeros((1, 1), dtype=np.int64)], (np.ones(1), idx, idx, 0),
                          0.5, 1)

        self._subs.append(
            self.session.declare_subscriber(f"hsmc/{self.pattern}/samples", self._on_samples)
        )
        if self.record_truth:
            self._subs.append(
                self.session.declare_subscriber(f"hsmc/{self.pattern}/truth", self._on_truth)
            )
        self._subs.append(  # publishers' end-of-stream markers
            self.session.declare_subscriber(f"hsmc/{self.pattern}/end", self._on_end)
        )
        # a channel (not a callback) queryable: queries are answered on our thread
        self._queryable = self.session.declare_queryable(
            f"hsmc/{self.pattern}/model", zenoh.handlers.FifoChannel(64)
        )
        self._entities.append(self._queryable)
        self._entities.append(
            self.session.liveliness().declare_token(f"hsmc/_alive/learner/{self.name}")
        )
        agents = set(self.processors)
        if not any(c in self.pattern for c in "*$"):
            agents.add(self.pattern)  # one known agent: be ready before its first sample
        for agent in sorted(agents):
            self._declare_agent(agent, wait=True)

    def _enqueue(self, kind: str, sample: Any) -> None:
        key = str(sample.key_expr)
        size = len(sample.payload)
        if size > wire.MAX_PAYLOAD_BYTES:  # not even copied: reported as malformed later
            item = (kind, key, b"", f"{OVERSIZE};{size}")
        else:
            item = (kind, key, sample.payload.to_bytes(), str(sample.encoding))
        deadline = time.monotonic() + self.queue_block
        while self._qbytes + len(item[2]) > QUEUE_BYTES and time.monotonic() < deadline:
            time.sleep(0.001)  # the byte budget is full: back-pressure like a full queue
        if self._qbytes + len(item[2]) <= QUEUE_BYTES:
            try:
                self._q.put(item, timeout=max(deadline - time.monotonic(), 0.0))
                with self._drops_lock:
                    self._qbytes += len(item[2])
                return
            except queue.Full:
                pass
        agent = agent_of(key, kind)  # a real stall: drop, count, report
        with self._drops_lock:
            self._drops[agent] = self._drops.get(agent, 0) + 1

    def _take(self, timeout: float | None) -> tuple[str, str, bytes, str] | None:
        """The next queued message (None if none within ``timeout``; 0 = don't wait)."""
        try:
            item = self._q.get(timeout=timeout) if timeout else self._q.get_nowait()
        except queue.Empty:
            return None
        with self._drops_lock:
            self._qbytes -= len(item[2])
        return item

    def _on_samples(self, sample: Any) -> None:  # zenoh thread: copy and hand over only
        self._enqueue("samples", sample)

    def _on_truth(self, sample: Any) -> None:
        self._enqueue("truth", sample)

    def _on_end(self, sample: Any) -> None:
        self._enqueue("end", sample)

    def _declare_agent(self, agent: str, wait: bool = False) -> None:
        import zenoh

        block = zenoh.CongestionControl.BLOCK
        est = self.session.declare_publisher(f"hsmc/{agent}/estimates", congestion_control=block)
        ev = self.session.declare_publisher(
            f"hsmc/{agent}/events", congestion_control=block, encoding=wire.JSON_ENCODING
        )
        token = self.session.liveliness().declare_token(f"hsmc/{agent}/alive/learner")
        self._pubs[agent] = (est, ev, token)
        # A client session filters puts by the subscribers its router has told it about; that
        # news arrives asynchronously after the declaration, so the first estimates could be
        # dropped at the source. Agents known at start get a moment to learn about their
        # subscribers; an agent created by its first sample does not (waiting there would
        # stall every agent's ingestion, up to MATCH_WAIT per new agent).
        deadline = time.monotonic() + (MATCH_WAIT if wait else 0.0)
        while not est.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.005)

    @property
    def processors(self) -> dict[str, AgentProcessor]:
        return self.agents.processors

    def processor(self, agent: str) -> AgentProcessor:
        proc = self.agents.get(agent)
        if agent not in self._pubs:
            self._declare_agent(agent)
        return proc

    # -- the loop ------------------------------------------------------------------------
    def _publish_events(self, agent: str, events: list[dict[str, Any]]) -> None:
        pub = self._pubs[agent][1]
        for ev in events:
            pub.put(wire.encode_event(ev, wire.JSON_ENCODING))

    def handle(self, kind: str, key: str, payload: bytes, encoding: str) -> int:
        """Process one queued message; returns the number of samples learned."""
        self.last_message = time.monotonic()
        agent = agent_of(key, kind)
        if not agent or agent.startswith("/") or agent.endswith("/"):
            log.warning("ignoring %s on %r: no agent id in the key", kind, key)
            return 0
        if kind == "truth":
            if encoding.startswith(OVERSIZE):
                log.warning("agent %s: oversize truth message dropped", agent)
            else:
                ev = self.agents.truth(agent, payload, encoding)
                if ev is not None and agent in self._pubs:
                    self._publish_events(agent, [ev])
            return 0
        if kind == "end":
            self._end_marker(agent, payload)
            return 0
        if encoding.startswith(OVERSIZE) and agent not in self.processors:
            log.warning("agent %s (not created): oversize message dropped", agent)
            return 0
        if not encoding.startswith(OVERSIZE):
            if self.agents.admit(agent, payload, encoding) is None:
                return 0
        proc = self.processor(agent)
        if encoding.startswith(OVERSIZE):
            size = int(encoding.rpartition(";")[2])
            reason = f"oversize payload ({size} bytes > {wire.MAX_PAYLOAD_BYTES})"
            self._publish_events(agent, [proc.reject(reason, size)])
            return 0
        if agent in self.failed:
            self._publish_events(agent, [proc.report_dropped(1)])
            return 0
        try:
            res = proc.process(payload, encoding)
        except Exception as exc:  # a bug, not bad input: isolate this agent, keep serving
            log.exception("agent %s: learner failed; its input is dropped from now on", agent)
            self.failed.add(agent)
            self._publish_events(agent, [{"kind": ERROR, "agent": agent, "reason": repr(exc)}])
            return 0
        return self._publish(agent, res)

    def _publish(self, agent: str, res: Any) -> int:
        """A message's estimates and events out; returns the samples it learned."""
        if res.batch is not None:
            for part in res.parts or [res.payload]:
                self._pubs[agent][0].put(part, encoding=res.encoding)
        if res.events:
            self._publish_events(agent, res.events)
        return 0 if res.batch is None else len(res.batch)

    # -- many messages at once: groups per agent, agents waiting for their job ------------
    def serve(self, items: list[tuple[str, str, bytes, str]], wait: bool = False) -> int:
        """Handle messages taken from the queue; returns the samples learned. Consecutive
        sample messages of an agent are learned as one group (:mod:`.coalesce`: same
        estimates, one ``learn_many``); an agent that would wait for its re-clustering job
        holds its messages, in order, until the job is done (``wait=False``), so that the
        other agents go on. Each agent's messages keep their order."""
        groups: dict[str, list[tuple[str, str, bytes, str]]] = {}
        n = 0
        for item in items:
            kind, key, _, encoding = item
            agent = agent_of(key, kind)
            if agent in self._held:
                self._hold(agent, [item])
                continue
            if (kind == "samples" and not encoding.startswith(OVERSIZE)
                    and agent in self._pubs and agent in self.processors
                    and agent not in self.failed):
                groups.setdefault(agent, []).append(item)
                continue
            if agent in groups:  # its earlier samples first
                n += self._learn_group(agent, groups.pop(agent), wait)
                if agent in self._held:
                    self._hold(agent, [item])
                    continue
            n += self.handle(*item)
        for agent, group in groups.items():
            n += self._learn_group(agent, group, wait)
        return n

    def _learn_group(self, agent: str, items: list[tuple[str, str, bytes, str]],
                     wait: bool) -> int:
        proc = self.processors[agent]
        self.last_message = time.monotonic()
        try:
            results, done = process_many(proc, [(it[2], it[3]) for it in items], wait)
        except Exception as exc:  # a bug, not bad input: isolate this agent, keep serving
            log.exception("agent %s: learner failed; its input is dropped from now on", agent)
            self.failed.add(agent)
            self._publish_events(agent, [{"kind": ERROR, "agent": agent, "reason": repr(exc)},
                                         proc.report_dropped(len(items))])
            return 0
        n = sum(self._publish(agent, r) for r in results)
        if done < len(items):
            self._hold(agent, items[done:])
        return n

    def _hold(self, agent: str, items: list[tuple[str, str, bytes, str]]) -> None:
        """Keep an agent's messages until its job is done; past the bounds, wait for it
        (the agent's own stall, as without holding)."""
        held = self._held.setdefault(agent, [])
        held.extend(items)
        self._held_bytes += sum(len(it[2]) for it in items)
        if len(held) > HOLD_MESSAGES or self._held_bytes > HOLD_BYTES:
            self._release(agent, wait=True)

    def _release(self, agent: str, wait: bool) -> int:
        items = self._held.pop(agent)
        self._held_bytes -= sum(len(it[2]) for it in items)
        return self.serve(items, wait)

    def _release_done(self) -> int:
        """Serve the held messages of agents whose job has finished."""
        return sum(self._release(a, False) for a in list(self._held)
                   if not job_running(self.processors[a].learner))

    def _end_marker(self, agent: str, payload: bytes) -> None:
        """``hsmc/<agent>/end``: ``{"last_seq": N}`` from a publisher that has finished."""
        proc = self.processors.get(agent)
        try:
            obj = wire.json_codec.loads(payload)
            last = obj["last_seq"]
            if isinstance(last, bool) or not isinstance(last, int) or not 0 <= last <= wire.SEQ_MAX:
                raise ValueError
        except (ValueError, KeyError):
            log.warning("agent %s: malformed end marker ignored (expected {\"last_seq\": N})",
                        agent)
            return
        if proc is None:
            log.warning("agent %s: end of stream at seq %d but none of its samples arrived",
                        agent, last)
            return
        self._publish_events(agent, [proc.end_of_stream(last)])

    def _flush_drops(self) -> None:
        with self._drops_lock:
            drops, self._drops = self._drops, {}
        for agent, n in drops.items():
            if not agent or agent not in self.processors:  # drops never create an agent
                log.warning("queue full: dropped %d message(s) of %r (no agent yet)", n, agent)
                continue
            proc = self.processor(agent)
            self._publish_events(agent, [proc.report_dropped(n)])

    def _answer_queries(self) -> None:
        import zenoh

        while (query := self._queryable.try_recv()) is not None:
            with query:
                asked = query.key_expr
                hits = [
                    a for a in self.processors if asked.intersects(zenoh.KeyExpr(f"hsmc/{a}/model"))
                ]
                for agent in hits:
                    query.reply(
                        f"hsmc/{agent}/model",
                        json.dumps(self.model(agent)),
                        encoding=wire.JSON_ENCODING,
                    )
                if not hits and not any(c in str(asked) for c in "*$"):
                    query.reply_err(f"no agent {str(asked)[5:-6]!r} here yet")

    def model(self, agent: str) -> dict[str, Any]:
        """The model snapshot summary answered on ``hsmc/<agent>/model``."""
        proc = self.processors[agent]
        return {"agent": agent, **proc.learner.summary(), "stream": proc.counters.as_dict(),
                "last_seq": proc.last_seq}

    @property
    def n_samples(self) -> int:
        return self.agents.n_samples

    def save(self, budget_s: float | None = None) -> int:
        """Checkpoint the agents that learned since their last snapshot (within
        ``budget_s`` seconds, all when None); returns how many agents are still unsaved."""
        healthy = {a: p for a, p in self.processors.items() if a not in self.failed}
        if not self.checkpoint or not healthy:  # a failed learner never overwrites a snapshot
            return 0
        if self._ckpt is None:
            self._ckpt = Checkpointer(self.checkpoint)
        n = self._ckpt.step(healthy, budget_s)
        left = len(self._ckpt.dirty(healthy))
        if n:
            log.info("checkpoint: %d agent(s) written to %s, %d left", n, self.checkpoint, left)
        return left

    def run(
        self,
        stop: StopFlag,
        *,
        max_samples: int | None = None,
        max_duration: float | None = None,
        idle_exit: float | None = None,
        on_tick: Callable[[LearnerService], None] | None = None,
    ) -> dict[str, Any]:
        """Serve until stopped (signal, ``max_samples``, ``max_duration``, or ``idle_exit``
        seconds without input after the first message), then shut down cleanly."""
        self.started = t_tick = t_ckpt = time.monotonic()
        saving = False
        try:
            while not stop.is_set():
                if self._held:
                    self._release_done()
                item = self._take(HELD_POLL if self._held else 0.02)
                if item is not None:
                    items = [item]
                    while len(items) < PASS_MESSAGES and (more := self._take(0)) is not None:
                        items.append(more)
                    self.serve(items)
                    self.last_message = time.monotonic()  # idle counts from its end
                now = time.monotonic()
                if now - t_tick >= 0.25 or item is None:  # housekeeping: cheap
                    self._flush_drops()
                    self._answer_queries()
                if now - t_tick >= 0.25:
                    if on_tick is not None:
                        on_tick(self)
                    t_tick = now
                if self.checkpoint and (saving or now - t_ckpt >= self.checkpoint_every):
                    # incremental: a few agents per pass, ingestion keeps going between
                    saving = self.save(CHECKPOINT_BUDGET) > 0
                    t_ckpt = now
                if max_samples is not None and self.n_samples >= max_samples:
                    break
                if max_duration is not None and now - self.started >= max_duration:
                    break
                if (idle_exit and self.last_message and now - self.last_message >= idle_exit
                        and self._q.empty() and not self._held):  # a backlog is not idle
                    self._ended = self.last_message  # the report's seconds exclude the wait
                    break
        finally:
            self.shutdown()
        return self.report()

    def shutdown(self) -> None:
        """Learn what is already queued (bounded), flush, checkpoint, close. The
        subscribers stay declared until the end, so what arrives meanwhile is counted: the
        samples seen and not learned are reported per agent as ``unlearned`` (seq gap from
        the last learned sample to the highest seq seen)."""
        deadline = time.monotonic() + DRAIN_SECONDS
        for agent in list(self._held):  # older than anything queued
            if time.monotonic() < deadline:
                self._release(agent, wait=True)
        while time.monotonic() < deadline:
            item = self._take(0)
            if item is None:
                break
            self.serve([item], wait=True)
        left = self._count_unlearned()
        for s in self.sinks:
            try:
                s.close()
            except Exception:  # a broken sink must not cost the checkpoint
                log.exception("closing sink %r failed", s)
        self.sinks.clear()
        try:
            unsaved = self.save(SHUTDOWN_CHECKPOINT_BUDGET)
            if unsaved:  # they keep their previous, consistent snapshot: said, not hidden
                log.warning("shutdown: %d agent(s) not re-checkpointed within %.1f s; their "
                            "checkpoint is the previous one (raise --checkpoint-every's "
                            "frequency or lower --max-agents)", unsaved,
                            SHUTDOWN_CHECKPOINT_BUDGET)
            self.checkpoint_unsaved = unsaved
        finally:
            # zenoh has no flush: closing right after the last put can discard messages
            # still in the transmit queue (seen through a router), so linger briefly.
            time.sleep(LINGER_SECONDS)
            for sub in self._subs:
                sub.undeclare()
            self._subs.clear()
            left += self._count_unlearned()
            for proc in self.processors.values():
                proc.close_stream()
            if left:
                log.warning("shutdown: %d queued message(s) not learned (counted as dropped "
                            "and their samples as unlearned)", left)
            self._flush_drops()
            for est, ev, token in self._pubs.values():
                est.undeclare()
                ev.undeclare()
                token.undeclare()
            self._pubs.clear()
            for ent in self._entities:
                ent.undeclare()
            self._entities.clear()

    def _count_unlearned(self) -> int:
        """Empty the queue without learning: count messages as dropped and their samples
        (by seq, past the last learned one) as unlearned. Returns the messages."""
        left = 0
        top: dict[str, int] = {}
        held = [it for items in self._held.values() for it in items]
        self._held.clear()
        self._held_bytes = 0
        while (item := held.pop(0) if held else self._take(0)) is not None:
            kind, key, payload, encoding = item
            if kind != "samples":
                continue
            left += 1
            agent = agent_of(key, kind)
            with self._drops_lock:
                self._drops[agent] = self._drops.get(agent, 0) + 1
            try:
                seq = wire.decode_samples(payload, encoding).seq
            except ValueError:
                continue
            top[agent] = max(top.get(agent, -1), int(seq.max()))
        for agent, hi in top.items():
            proc = self.processors.get(agent)
            if proc is None or proc.last_seq is None:
                continue
            if proc.last_seq < hi <= proc.last_seq + MAX_SEQ_JUMP:
                proc.counters.unlearned += hi - proc.last_seq
        return left

    def report(self) -> dict[str, Any]:
        end = getattr(self, "_ended", None) or time.monotonic()
        out = self.agents.report(end - self.started)
        if self.checkpoint:
            out["checkpoint_unsaved"] = getattr(self, "checkpoint_unsaved", 0)
        return out
