"""The online learner: sample -> prototype state -> window graphs -> partitions -> tracker.

Everything that changes the estimates happens at deterministic points of the stream:
prototype updates every ``block`` samples (global index), a re-clustering is triggered
every ``recluster_every`` transitions (the interval doubles, up to the window length, while
the partition stays the same) and takes effect ``apply_delay`` transitions later
(``change_apply_delay`` for one a detected change triggered, ``recall_apply_delay`` for
one the context memory brought forward ``recall_delay`` transitions after a change).
The re-clustering itself is a pure job handed to an executor (inline by default, a
thread in the service), its independent scores to ``job_map`` (``map`` by default, a
thread pool's in the service), so live, replayed and offline runs give identical
estimates, however the samples were batched and however many threads ran the job.
"""

from __future__ import annotations

from dataclasses import asdict, replace
from typing import Any

import numpy as np

from ..events import (
    CHANGE_DETECTED,
    CONTEXT_RETURNED,
    NEW_CONTEXT,
    NEW_STATES,
    RECLUSTER,
    RETIRED_CONTEXT,
)
from . import inspection
from .config import LearnerConfig
from .contexts import ContextModels
from .discretizer import Discretizer, check_channels, sensor_changes
from .estimate import Estimate, assemble, concat, empty
from .fast_block import FastBlock
from .kernels import cusum, shift_counts
from .learner_state import Snapshots
from .memory import ContextMemory, Signature
from .recall import Recall
from .recluster import Partition, recluster
from .scaling import CLIP
from .tracker import IdTable, local_index, match_ids, remap_posterior, track
from .validate import check_batch
from .window import TransitionWindow

__all__ = ["LearnerConfig", "Learner", "Estimate", "InlineExecutor"]


def doubling_end(cfg: LearnerConfig) -> int:
    """The trigger of the schedule's last doubling job (1 000, 2 000, 4 000, then 8 000 by
    default). Before it a job after a detected change is a plain full search, without
    its look at fresh contexts for the transitions since the change: every doubling job
    re-clusters the whole window anyway, and in a world still being explored most early
    detections are false alarms (translate-rotate-3x2 seeds 0 and 1 at samples 1 600 and
    3 900, and 1 600; translate5 seed 2 at 1 400), whose looks cost the most of the first
    8 000 transitions and steered the next jobs. The detection itself stays, with all
    else it does (a sooner job, the interval reset): a context first seen during these
    jobs needs it (not watching at all before 8 000 took arm seeds 4 and 7 from 0.845 and
    0.905 to 0.167 and 0.639)."""
    t = cfg.first_recluster
    while doubles(t, cfg):
        t *= 2
    return t


def doubles(trigger: int, cfg: LearnerConfig) -> bool:
    """Whether the job triggered at ``trigger`` is followed by one at twice it: early in a
    stream, while twice it is within both the window and ``recluster_every``."""
    return 2 * trigger <= min(cfg.recluster_every, cfg.window)


class _Done:
    def __init__(self, value: Any) -> None:
        self._value = value

    def result(self, timeout: float | None = None) -> Any:
        return self._value


class InlineExecutor:
    """Runs a job at submission. Any object with ``submit(fn, *args, **kw) -> .result()``
    (e.g. ``concurrent.futures.ThreadPoolExecutor``) can replace it."""

    def submit(self, fn, *args, **kw):
        return _Done(fn(*args, **kw))


class Learner(Recall, Snapshots, FastBlock):
    """Online, hierarchical learner of sensorimotor contexts (see the README).

    ``executor`` runs the re-clustering jobs (inline by default; anything with the
    ``concurrent.futures.Executor`` call ``submit(fn, *args, **kwargs)``, as the job's
    optional inputs go by keyword); ``job_map`` runs the
    independent scores inside a job (``map`` by default; a thread pool's ``map`` lets a
    job use several cores, as its kernels release the GIL). Neither changes an estimate."""

    def __init__(self, config: LearnerConfig | None = None, *, executor=None,
                 job_map=None, **overrides):
        cfg = config or LearnerConfig()
        if overrides:
            cfg = cfg.replace(**overrides)
        self.config = cfg
        self.executor = executor or InlineExecutor()
        self.job_map = job_map
        self.protos = self._new_prototypes()
        self.window = TransitionWindow(cfg.window + 1)
        self.dims: tuple[int, int] | None = None
        self.n_samples = 0
        self.n_transitions = 0
        self.n_duplicates = 0
        self.last_state = -1
        self.last_rates: np.ndarray | None = None  # last sample's change channels
        # windowed counts of (state row -> sensor state) moves
        self.counts = np.zeros((cfg.n_prototypes * cfg.commands, cfg.n_prototypes))
        self.marginal = self.counts.copy()  # counts as of the last block boundary
        self.p_dup = 0.5  # duplicate rate as of the last block boundary
        self._warm: list[np.ndarray] = []
        self._block_x: list[np.ndarray] = []
        self._block_s: list[np.ndarray] = []
        self.partition: Partition | None = None
        self.tables = [IdTable() for _ in range(cfg.n_levels)]  # stable ids per level
        self.alpha = np.zeros(0)
        self.version = 0
        self.next_trigger = cfg.first_recluster
        self.interval = cfg.recluster_every
        self.pending: dict[str, Any] | None = None
        self.memory = ContextMemory(capacity=cfg.memory)  # contexts that left the window
        self.signatures: dict[int, Signature] = {}  # of the contexts in effect, by id
        self.frozen: dict[int, int] = {}  # ids whose remembered signature stays (recall)
        self.cusum = 0.0  # excess surprise accumulated since the partition took effect
        self.change_at = -1  # transition of the last detected change (-1: none pending)
        self.last_change = -1  # the same, kept after its job is submitted (-1: none yet)
        self.recall_at = -1  # transition of a pending look at the memory after a change
        self.expect = 0.0  # bits per transition the partition expects of its own data
        self._events: list[dict[str, Any]] = []

    # ------------------------------------------------------------------ public API
    def learn_one(self, motor, sensor) -> Estimate:
        """One sample (1-D motor and sensor vectors)."""
        return self.learn_many(np.atleast_2d(motor), np.atleast_2d(sensor))

    def learn_many(self, motor, sensor) -> Estimate:
        """A batch of samples, arrays (n, dm) and (n, ds), in stream order."""
        motor, sensor = check_batch(motor, sensor, self.dims)
        if self.dims is None:
            check_channels(self.config.change_channels, sensor.shape[1])
            self.dims = (motor.shape[1], sensor.shape[1])
        if self.config.change_channels:
            changes, self.last_rates = sensor_changes(sensor, self.config.change_channels,
                                                      self.last_rates)
            x = np.hstack([motor, sensor, changes])
        else:
            x = np.concatenate((motor, sensor), axis=1)  # (np.hstack, without its checks)
        parts = []
        i = 0
        while i < len(x):
            if not self.protos.ready:
                room = self.config.warmup - sum(len(w) for w in self._warm)
                chunk = x[i : i + room]
                parts.append(self._warmup(chunk))
            else:
                room = self.config.block - (self.n_samples % self.config.block)
                chunk = x[i : i + room]
                parts.append(self._block(chunk))
            i += len(chunk)
        return concat(parts)

    def pop_events(self) -> list[dict[str, Any]]:
        """Events since the last call (re-clusterings, new and retired contexts)."""
        ev, self._events = self._events, []
        return ev

    @property
    def level_ids(self) -> list[np.ndarray]:
        """Public context ids of each level, indexed by the partition's local contexts."""
        return [t.ids for t in self.tables]

    @property
    def buffered_samples(self) -> int:
        """Warm-up samples held but not yet states: they all become transitions when the
        warm-up ends, so a caller bounding the transitions ``n`` more samples can add
        (each adds at most one) must count them too."""
        return sum(len(w) for w in self._warm)

    @property
    def earliest_trigger(self) -> int:
        """The first transition count at which a re-clustering may be triggered: the next
        scheduled (or change-triggered) one, or a pending look at the memory."""
        if self.recall_at >= 0:
            return min(self.next_trigger, self.recall_at)
        return self.next_trigger

    @property
    def n_levels(self) -> int:
        return self.config.n_levels

    def summary(self) -> dict[str, Any]:
        """A JSON-able description of the current model."""
        levels = []
        occ = self._level_occupancy()
        for lv in range(self.n_levels):
            ids = self.level_ids[lv]
            levels.append({"level": lv + 1, "contexts": {str(int(i)): int(n) for i, n in
                                                          zip(ids, occ[lv], strict=True)}})
        return {
            "version": self.version, "n_samples": self.n_samples,
            "n_transitions": self.n_transitions, "n_prototypes": self.config.n_prototypes,
            "levels": levels, "config": asdict(self.config),
        }

    # ------------------------------------------------------------------ stream
    def _warmup(self, x: np.ndarray) -> Estimate:
        self._warm.append(x)
        n = len(x)
        self.n_samples += n
        if sum(len(w) for w in self._warm) >= self.config.warmup:
            data = np.vstack(self._warm)
            self._warm = []
            self.protos.fit_warmup(data, self.dims[0])
            states = self.protos.classify(data)
            keep = np.r_[True, states[1:] != states[:-1]]
            seq = states[keep]
            self.n_duplicates += int((~keep).sum())
            self._append(seq, np.full((len(seq), self.n_levels), -1),
                         data[keep] if self.config.rereads else None)
            self.n_transitions += len(seq) - 1
            self.last_state = int(states[-1])
            self.marginal = self.counts.copy()
            self.p_dup = (self.n_duplicates + 1.0) / (len(states) + 1.0)
        return empty(n, self.n_levels, self.version)

    def _block(self, x: np.ndarray) -> Estimate:
        cfg = self.config
        p_dup = self.p_dup
        states = self.protos.classify(x)
        fast = self._fast_block(x, states)  # the usual batch, in one compiled pass
        if fast is not None:
            return fast
        prevs = np.concatenate(([self.last_state], states[:-1]))
        move = states != prevs
        mv = np.flatnonzero(move)
        posts, bits, vers, ctxs = [], np.empty(len(mv)), np.empty(len(mv), np.int64), []
        start = self._current_view()
        j = 0
        while j < len(mv):
            if self.pending and self.n_transitions >= self.pending["apply_at"]:
                self._apply()
            if 0 <= self.recall_at <= self.n_transitions and not self.pending:
                self._probe()
            if self.n_transitions >= self.next_trigger and not self.pending:
                self._trigger()
            stop = len(mv)
            limit = self.pending["apply_at"] if self.pending else self.earliest_trigger
            stop = min(stop, j + max(limit - self.n_transitions, 1))
            seg = mv[j:stop]
            p, c = prevs[seg], states[seg]
            post, lp, ctx = self._filter(p, c)
            self._watch(lp)
            posts.append((self.level_ids[0], post))
            bits[j:stop] = -lp - np.log2(1.0 - p_dup)
            vers[j:stop] = self.version
            ctxs.append(ctx)
            self._append(c, ctx, x[seg] if cfg.rereads else None)
            self.n_transitions += len(seg)
            j = stop
        self._close_batch(x, states, len(mv))
        return assemble(states, move, posts, bits, vers, ctxs, start, p_dup, self.n_levels)

    def _close_batch(self, x: np.ndarray, states: np.ndarray, moves: int) -> None:
        """A batch's transitions are through: count its duplicates, keep its samples for
        the prototype update, and update at the block boundary."""
        self.n_duplicates += int(len(states) - moves)
        self.last_state = int(states[-1])
        self._block_x.append(x)
        self._block_s.append(states)
        self.n_samples += len(states)
        if self.n_samples % self.config.block == 0:
            self._end_block()

    def _end_block(self) -> None:
        """Block boundary: prototype updates and the statistics frozen for the next block."""
        one = len(self._block_x) == 1  # a block of one batch (the usual): no copies
        block_x = self._block_x[0] if one else np.vstack(self._block_x)
        moved = self.protos.update(block_x,
                                   self._block_s[0] if one else np.concatenate(self._block_s))
        if moved:
            self._relocate(moved, block_x[-1])
        self._block_x, self._block_s = [], []
        self.p_dup = (self.n_duplicates + 1.0) / (self.n_transitions + self.n_duplicates + 2.0)
        if self.partition is None:
            self.marginal = self.counts.copy()

    def _filter(self, prev: np.ndarray, cur: np.ndarray):
        """Posteriors, log2 predictive probabilities and contexts per level."""
        if self.partition is None:
            c = self.marginal
            row = c[prev].sum(1)
            lp = np.log2((c[prev, self.protos.dest(cur)] + 1.0 / (c.shape[1] - 1)) / (row + 1.0))
            return np.zeros((len(cur), 0)), lp, np.full((len(cur), self.n_levels), -1)
        post, lp, self.alpha = track(self.partition.models, self.alpha, prev, cur)
        return post, lp, self._contexts_of(post.argmax(1))

    def _relocate(self, moved: dict[int, int], last_x: np.ndarray) -> None:
        """Prototypes moved to novel regions: a moved prototype's past occurrences in the
        window go to the prototype that now covers its old place, so the window's graphs
        keep meaning what was seen. With ``reread_window`` the window's samples are read
        again with the new vocabulary instead (what was seen in a region before it had
        states of its own gets them too)."""
        if self.window.points is not None:
            self.window.reclassify(self.protos.classify)
            self.last_state = int(self.protos.classify(last_x[None])[0])
        else:
            self.window.remap(moved)
        self.counts = self._window_counts()
        self._events.append({"kind": NEW_STATES, "sample": self.n_samples,
                             "states": sorted(moved)})

    def _watch(self, lp: np.ndarray) -> None:
        """Change detection: a one-sided CUSUM of the surprise above what the partition
        expects of its own data (its leave-one-out predictive log-likelihood). Crossing
        ``change_threshold`` bits schedules a re-clustering ``change_delay`` transitions
        later (at a fixed transition count, so batching cannot move it) and resets the
        re-clustering interval: the world no longer looks like the contexts in effect."""
        cfg = self.config
        if not self.watching or not len(lp):
            return  # nothing to watch, or a change is already waiting for its re-clustering
        self._watched(*cusum(self.cusum, lp, self.expect, cfg.change_slack,
                             cfg.change_threshold))

    def _watched(self, level: float, hit: int) -> None:
        """The CUSUM's ``level`` after a segment, or its ``hit`` (the segment's first
        step above the threshold, -1: none), with ``n_transitions`` at the segment's start."""
        cfg = self.config
        if hit < 0:
            self.cusum = level
            return
        at = self.n_transitions + hit + 1
        self.cusum = 0.0
        self.change_at = self.last_change = at
        self.interval = cfg.recluster_every
        self.next_trigger = min(self.next_trigger, at + cfg.change_delay)
        if cfg.recall_delay and self.memory.ids and at + cfg.recall_delay < self.next_trigger:
            self.recall_at = at + cfg.recall_delay  # a remembered context may be back
        self._events.append({"kind": CHANGE_DETECTED, "sample": self.n_samples,
                             "transition": at, "recluster_at": self.next_trigger})

    @property
    def watching(self) -> bool:
        """Whether the change detector reads the next transitions: there is a partition to
        be surprised by, no job is pending and no detected change waits for its job (the
        service's grouping of messages relies on this too, :mod:`hsmc.service.coalesce`)."""
        return (self.partition is not None and not self.pending and self.change_at < 0
                and bool(self.config.change_threshold))

    def _contexts_of(self, local: np.ndarray) -> np.ndarray:
        out = np.empty((len(local), self.n_levels), dtype=np.int64)
        cur = local
        out[:, 0] = self.level_ids[0][cur]
        for lv, g in enumerate(self.partition.level_maps, start=1):
            cur = g[cur]
            out[:, lv] = self.level_ids[lv][cur]
        return out

    def _window_counts(self) -> np.ndarray:
        """The windowed (state row -> sensor state) counts, rebuilt from the window."""
        seq = self.window.ordered()[0]
        counts = np.zeros((self.protos.n_rows, self.protos.n_states))
        if len(seq) > 1:
            np.add.at(counts, (seq[:-1], self.protos.dest(seq[1:])), 1.0)
        return counts

    def _append(self, states: np.ndarray, labels: np.ndarray,
                points: np.ndarray | None) -> None:
        """Add states to the window, keeping the windowed counts in step (update/revert);
        ``points``: their samples, kept under ``reread_window``."""
        win = self.window
        first = win.last
        n_old = min(win.total, win.size)
        drop = max(n_old + len(states) - win.size, 0)
        seq = win.oldest(drop + 1) if drop else states[:0]
        chain = np.concatenate(([first], states)) if first >= 0 else states
        dest = self.protos.dest  # one compiled pass instead of two np.add.at
        shift_counts(self.counts, seq[:-1], dest(seq[1:]), chain[:-1], dest(chain[1:]))
        keep = points is not None and (win.points is not None or not win.total)
        win.extend(states, labels[:, 0] if labels.ndim == 2 else labels,
                   points if keep else None)

    # ------------------------------------------------------------------ re-clustering
    def _trigger(self, fast: bool = False) -> None:
        self.recall_at = -1
        states, labels = self.window.ordered()
        k_hint = self.partition.models.n_contexts if self.partition else None
        prev_models = self.partition.models if self.partition else None
        nbrs = self.protos.neighbours(self.config.neighbours) if self.config.neighbours else None
        motor = self.motor_coordinates() if nbrs is not None and self.config.near_cut else None
        recent = self.n_transitions - self.change_at if self.change_at >= 0 else None
        if recent is not None and self.n_transitions < doubling_end(self.config):
            recent = None  # a doubling job reads the whole window anew: see doubling_end
        self.change_at = -1
        steady = self._steady(len(states), recent)
        narrow = not steady and self._held(recent) and self.config.narrow_search
        seeds = self._memory_seeds(states, recent) if not steady else None
        future = self._submit(states, k_hint, prev_models, nbrs, recent, steady, seeds, motor,
                              narrow)
        cfg = self.config  # early: a share of the stream, floored, at most apply_delay
        early = int(self.n_transitions * cfg.early_apply_share)
        delay = min(cfg.apply_delay, max(early, 1, cfg.min_apply_delay))
        if recent is not None and cfg.change_apply_delay is not None:  # a detected change:
            delay = min(delay, max(cfg.change_apply_delay, cfg.min_apply_delay))  # sooner
        if fast:  # a remembered context is back: sooner still
            delay = min(delay, max(cfg.recall_apply_delay, cfg.min_apply_delay))
        self.pending = {"apply_at": self.n_transitions + delay,
                        "future": future, "labels": labels[1:], "trigger": self.n_transitions,
                        "states": states, "k_hint": k_hint, "neighbours": nbrs,
                        "recent": recent, "steady": steady, "seeds": seeds, "motor": motor,
                        "narrow": narrow}
        self.next_trigger = self.n_transitions + self.interval

    def motor_coordinates(self) -> np.ndarray | None:
        """The prototypes' motor coordinates (P, dm) in position mode, a job's input (for
        its nearly disjoint manifolds); None with commands, where states are sensor
        readings."""
        if self.config.motor == "command":
            return None
        return np.array(self.protos.centers[:, : self.protos.n_motor], dtype=float)

    def _submit(self, states, k_hint, prev_models, nbrs, recent, steady, seeds=None,
                motor=None, narrow=False):
        """Hand a re-clustering job to the executor (its scores to ``job_map``, if set:
        a process pool cannot take a thread pool's map, so none is passed by default)."""
        kw = {"pmap": self.job_map} if self.job_map is not None else {}
        if seeds is not None:
            kw["seeds"] = seeds
        if motor is not None:
            kw["motor"] = motor
        if narrow:
            kw["narrow"] = True
        return self.executor.submit(recluster, states, self.config.n_prototypes,
                                    self.config, k_hint, prev_models, nbrs, recent, steady, **kw)

    def _held(self, recent: int | None) -> bool:
        """The last partition held (its interval doubled) and no change was detected
        since: the world looks as it did, so a job need not look far from its k."""
        return (self.partition is not None and recent is None
                and self.interval > self.config.recluster_every)

    def _steady(self, n_states: int, recent: int | None) -> bool:
        """Whether the next job may only re-fit the contexts in effect (see
        :func:`recluster`): the last partition held and no change was detected since
        (:meth:`_held`), and the window is full (while it grows, more data may show more
        contexts, so the anytime refinement searches again, around the previous k:
        ``narrow_search``). Nor while the window still holds transitions from before the
        last detected change: a k chosen soon after a change, on little of the new world's
        data, is searched around again until the window is all after it (new walls among
        known ones kept three contexts for five when the re-fits took over). A function
        of the learner's state, so a resumed run asks for the same job."""
        turned = self.last_change < 0 or self.n_transitions - self.last_change >= self.config.window
        return (self.config.steady_refit and self._held(recent) and n_states > self.config.window
                and turned)

    def _apply(self) -> None:
        pend, self.pending = self.pending, None
        part: Partition = pend["future"].result()
        stable = self._install(part, pend["labels"], pend["states"], pend["trigger"])
        cfg = self.config
        # re-cluster less often while nothing changes; every transition is still seen
        cap = max(cfg.window, cfg.recluster_every)  # doubling stops at the window length
        self.interval = min(2 * self.interval, cap) if stable else cfg.recluster_every
        step = self.interval
        if doubles(pend["trigger"], cfg):
            step = min(pend["trigger"], self.interval)  # early in a stream: at 2x, 4x, ...
        self.next_trigger = pend["trigger"] + step

    def _install(self, part: Partition, old_labels: np.ndarray,
                 states: np.ndarray | None = None, trigger: int = 0) -> bool:
        """Put a partition in effect; True if its level-1 contexts are the previous ones."""
        k = part.models.n_contexts
        table, new, retired, overlap = match_ids(self.tables[0], old_labels, part.labels, k)
        returned = self._remember(table, new, retired, part, states, trigger)
        new = [i for i in new if i in set(table.ids.tolist())]
        kept = set(returned)  # recalled in this same re-clustering: it never left
        returned = [i for i in returned if i not in retired]
        retired = [i for i in retired if i not in kept]
        self.alpha = remap_posterior(self.alpha, overlap) if len(self.alpha) else np.full(k, 1 / k)
        tables = [table]
        events = [(1, new, retired)]
        cur_new = part.labels
        for lv, g in enumerate(part.level_maps, start=1):
            old_top = self._lift_ids(old_labels, lv)  # under the partition still in effect
            cur_new = g[cur_new]
            tab, new_l, ret_l, _ = match_ids(self.tables[lv], old_top, cur_new,
                                            int(g.max()) + 1)
            tables.append(tab)
            events.append((lv + 1, new_l, ret_l))
        if part.embedding is None and self.partition is not None:  # a steady re-fit:
            part = replace(part, embedding=self.partition.embedding,  # same contexts, the
                           node_labels=self.partition.node_labels)  # last spectral view
        self.partition = part
        self.tables = tables
        self.cusum = 0.0
        self.expect = -float(part.info.get("loglik", 0.0)) / np.log(2.0)
        level_ids = self.level_ids
        self.version += 1
        self._events.append({
            "kind": RECLUSTER, "sample": self.n_samples, "transition": self.n_transitions,
            "version": self.version, "contexts": [len(i) for i in level_ids],
            "switch_rate": part.info.get("switch"),
        })
        for old_id in returned:
            self._events.append({"kind": CONTEXT_RETURNED, "level": 1, "id": int(old_id),
                                 "sample": self.n_samples, "version": self.version})
        for lv, new_ids, ret in events:
            for i in new_ids:
                self._events.append({"kind": NEW_CONTEXT, "level": lv, "id": int(i),
                                     "sample": self.n_samples, "version": self.version})
            for i in ret:
                self._events.append({"kind": RETIRED_CONTEXT, "level": lv, "id": int(i),
                                     "sample": self.n_samples, "version": self.version})
        return self.version > 1 and not events[0][1] and not events[0][2] and not returned

    def _lift_ids(self, level1_ids: np.ndarray, lv: int) -> np.ndarray:
        """Level-lv ids of window transitions from their stored level-1 ids (under the
        partition in effect before the new one)."""
        if self.partition is None:
            return np.full(len(level1_ids), -1, dtype=np.int64)
        local = local_index(self.level_ids[0], level1_ids)
        out = np.full(len(local), -1, dtype=np.int64)
        ok = local >= 0
        cur = local[ok]
        for g in self.partition.level_maps[:lv]:
            cur = g[cur]
        out[ok] = self.level_ids[lv][cur]
        return out

    # ------------------------------------------------------------------ outputs
    def _current_view(self):
        """Posterior, ids, contexts and version in effect before a block's first move."""
        if self.partition is None:
            return np.zeros(0), self.level_ids[0], np.full(self.n_levels, -1), self.version
        cur = int(np.argmax(self.alpha))  # _contexts_of for one context, on scalars
        ctx = np.empty(self.n_levels, dtype=np.int64)
        ctx[0] = self.level_ids[0][cur]
        for lv, g in enumerate(self.partition.level_maps, start=1):
            cur = int(g[cur])
            ctx[lv] = self.level_ids[lv][cur]
        return self.alpha.copy(), self.level_ids[0], ctx, self.version

    def _level_occupancy(self) -> list[np.ndarray]:
        """Windowed share of transitions per context and level, for summaries."""
        if self.partition is None:
            return [np.zeros(0, dtype=np.int64)] * self.n_levels
        _, labels = self.window.ordered()
        out = []
        for lv in range(self.n_levels):
            ids = self.level_ids[lv]
            lifted = labels if lv == 0 else self._lift_ids(labels, lv)
            out.append(np.array([(lifted == i).sum() for i in ids], dtype=np.int64))
        return out

    def view(self) -> inspection.ModelView:
        """A read-only picture of the model so far (copies; the learner is not touched)."""
        return inspection.ModelView(
            version=self.version, levels=self.summary()["levels"],
            n_prototypes=self.config.n_prototypes,
            prototypes=self.protos.centers.copy() if self.protos.ready else None,
            transition_counts=self._state_counts(), partition=self.partition,
            level_ids=tuple(ids.copy() for ids in self.level_ids),
        )

    def _state_counts(self) -> np.ndarray:
        """Windowed sensor-state transition counts (P, P), summed over commands."""
        n, u = self.protos.n_states, self.protos.commands
        return self.counts.reshape(n, u, n).sum(1) if u > 1 else self.counts.copy()

    def inspect(self) -> dict[str, Any]:
        """What a viewer shows (see :func:`hsmc.core.inspection.inspect`)."""
        return inspection.inspect(self.view())

    @property
    def models(self) -> ContextModels | None:
        return self.partition.models if self.partition else None

    # ------------------------------------------------------------------ state (saving
    # and restoring: :mod:`hsmc.core.learner_state`)
    def _new_prototypes(self) -> Discretizer:
        cfg = self.config
        return Discretizer(cfg.n_prototypes, cfg.commands, seed=cfg.seed, novelty=cfg.novelty,
                           scale_decay=1.0 - cfg.block / cfg.window,
                           clip=CLIP if cfg.robust_scale else 0.0, settle=cfg.settle,
                           follow=cfg.novelty_follow, moved_usage=cfg.moved_start)
