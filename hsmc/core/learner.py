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

import copy
from dataclasses import asdict, replace
from typing import Any

import numpy as np

from .. import persist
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
from .kernels import cusum, shift_counts
from .memory import ContextMemory, Signature, density, signature, similarity
from .recluster import Partition, recluster
from .scaling import CLIP
from .spectral import Embedding
from .state_check import validate_state
from .tracker import IdTable, local_index, match_ids, remap_posterior, track
from .validate import check_batch
from .window import TransitionWindow

__all__ = ["LearnerConfig", "Learner", "Estimate", "InlineExecutor"]


class _Done:
    def __init__(self, value: Any) -> None:
        self._value = value

    def result(self, timeout: float | None = None) -> Any:
        return self._value


MIN_REMEMBERED = 1000  # window transitions a context must hold to be remembered
MIN_RECALLED = 200  # ... and to be compared with the remembered ones
RECALL_SIMILARITY = 0.3  # a look after a change: least likeness to a remembered context
SEED_DENSITY = 0.02  # least kernel density of a signature where it seeds a transition


class InlineExecutor:
    """Runs a job at submission. Any object with ``submit(fn, *args, **kw) -> .result()``
    (e.g. ``concurrent.futures.ThreadPoolExecutor``) can replace it."""

    def submit(self, fn, *args, **kw):
        return _Done(fn(*args, **kw))


class Learner:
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
        self.cusum = 0.0  # excess surprise accumulated since the partition took effect
        self.change_at = -1  # transition of the last detected change (-1: none pending)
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
            x = np.hstack([motor, sensor])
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
        prevs = np.concatenate(([self.last_state], states[:-1]))
        move = states != prevs
        n = len(x)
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
        self.n_duplicates += int(n - len(mv))
        self.last_state = int(states[-1])
        self._block_x.append(x)
        self._block_s.append(states)
        self.n_samples += n
        if self.n_samples % cfg.block == 0:
            self._end_block()
        return assemble(states, move, posts, bits, vers, ctxs, start, p_dup, self.n_levels)

    def _end_block(self) -> None:
        """Block boundary: prototype updates and the statistics frozen for the next block."""
        block_x = np.vstack(self._block_x)
        moved = self.protos.update(block_x, np.concatenate(self._block_s))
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
        if (self.partition is None or self.pending or self.change_at >= 0
                or not cfg.change_threshold or not len(lp)):
            return  # nothing to watch, or a change is already waiting for its re-clustering
        level, hit = cusum(self.cusum, lp, self.expect, cfg.change_slack, cfg.change_threshold)
        if hit < 0:
            self.cusum = level
            return
        at = self.n_transitions + hit + 1
        self.cusum = 0.0
        self.change_at = at
        self.interval = cfg.recluster_every
        self.next_trigger = min(self.next_trigger, at + cfg.change_delay)
        if cfg.recall_delay and self.memory.ids and at + cfg.recall_delay < self.next_trigger:
            self.recall_at = at + cfg.recall_delay  # a remembered context may be back
        self._events.append({"kind": CHANGE_DETECTED, "sample": self.n_samples,
                             "transition": at, "recluster_at": self.next_trigger})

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
    def _probe(self) -> None:
        """A look at the memory ``recall_delay`` transitions after a detected change: if
        the data since the change lands where a remembered context lived more than where
        any context in effect lives, the world has likely gone back to it, so its
        re-clustering runs now and takes effect ``recall_apply_delay`` later (a false
        alarm in a world that did not change keeps the slower path, with more data)."""
        self.recall_at = -1
        recent = self.n_transitions - self.change_at
        seq = self.window.ordered()[0][-recent:]
        occ = np.bincount(self.protos.dest(seq), minlength=self.config.n_prototypes)
        sig = signature(occ.astype(float), self.protos.centers)
        scale, width = self._likeness()
        mem = max((similarity(sig, s, scale, width) for s in self.memory.sigs), default=0.0)
        cur = max((similarity(sig, s, scale, width) for s in self.signatures.values()),
                  default=0.0)
        if mem >= RECALL_SIMILARITY and mem > cur:
            self._trigger(fast=True)

    def _trigger(self, fast: bool = False) -> None:
        self.recall_at = -1
        states, labels = self.window.ordered()
        k_hint = self.partition.models.n_contexts if self.partition else None
        prev_models = self.partition.models if self.partition else None
        nbrs = self.protos.neighbours(self.config.neighbours) if self.config.neighbours else None
        motor = self.motor_coordinates() if nbrs is not None and self.config.near_cut else None
        recent = self.n_transitions - self.change_at if self.change_at >= 0 else None
        self.change_at = -1
        steady = self._steady(len(states), recent)
        seeds = self._memory_seeds(states, recent) if not steady else None
        future = self._submit(states, k_hint, prev_models, nbrs, recent, steady, seeds, motor)
        cfg = self.config  # early: a quarter of the stream, floored, at most apply_delay
        delay = min(cfg.apply_delay, max(self.n_transitions // 4, 1, cfg.min_apply_delay))
        if recent is not None and cfg.change_apply_delay is not None:  # a detected change:
            delay = min(delay, max(cfg.change_apply_delay, cfg.min_apply_delay))  # sooner
        if fast:  # a remembered context is back: sooner still
            delay = min(delay, max(cfg.recall_apply_delay, cfg.min_apply_delay))
        self.pending = {"apply_at": self.n_transitions + delay,
                        "future": future, "labels": labels[1:], "trigger": self.n_transitions,
                        "states": states, "k_hint": k_hint, "neighbours": nbrs,
                        "recent": recent, "steady": steady, "seeds": seeds, "motor": motor}
        self.next_trigger = self.n_transitions + self.interval

    def _memory_seeds(self, states: np.ndarray, recent: int | None) -> np.ndarray | None:
        """For each transition since a detected change, the remembered context whose
        signature is densest where it lands, if that is denser than every context in
        effect there (else -1): the memory's guess at which old contexts are back, for
        the job to try (:func:`recluster`'s ``seeds``). None when there is nothing to
        guess (no change, an empty memory, no transition seeded, or ``recall_seeds``
        off)."""
        if not (self.config.recall_seeds and recent and self.memory.ids):
            return None
        scale, width = self._likeness()
        dens = np.stack([density(sig, self.protos.centers, scale, width)
                         for sig in self.memory.sigs + list(self.signatures.values())])
        m = len(self.memory.ids)
        best = np.argmax(dens, axis=0)  # (P,) the densest signature at each prototype
        floor = dens.max(0) >= SEED_DENSITY
        pick = np.where((best < m) & floor, best, -1)
        n = min(int(recent), len(states) - 1)  # transitions: the window's, at most
        seeds = pick[self.protos.dest(np.asarray(states[len(states) - n:]))]
        return seeds if (seeds >= 0).any() else None

    def motor_coordinates(self) -> np.ndarray | None:
        """The prototypes' motor coordinates (P, dm) in position mode, a job's input (for
        its nearly disjoint manifolds); None with commands, where states are sensor
        readings."""
        if self.config.motor == "command":
            return None
        return np.array(self.protos.centers[:, : self.protos.n_motor], dtype=float)

    def _submit(self, states, k_hint, prev_models, nbrs, recent, steady, seeds=None,
                motor=None):
        """Hand a re-clustering job to the executor (its scores to ``job_map``, if set:
        a process pool cannot take a thread pool's map, so none is passed by default)."""
        kw = {"pmap": self.job_map} if self.job_map is not None else {}
        if seeds is not None:
            kw["seeds"] = seeds
        if motor is not None:
            kw["motor"] = motor
        return self.executor.submit(recluster, states, self.config.n_prototypes,
                                    self.config, k_hint, prev_models, nbrs, recent, steady, **kw)

    def _steady(self, n_states: int, recent: int | None) -> bool:
        """Whether the next job may only re-fit the contexts in effect (see
        :func:`recluster`): the last partition held (its interval doubled), no change was
        detected since, and the window is full (while it grows, more data may show more
        contexts, so the anytime refinement searches again). A function of the learner's
        state, so a resumed run asks for the same job."""
        cfg = self.config
        return (cfg.steady_refit and self.partition is not None and recent is None
                and self.interval > cfg.recluster_every and n_states > cfg.window)

    def _apply(self) -> None:
        pend, self.pending = self.pending, None
        part: Partition = pend["future"].result()
        stable = self._install(part, pend["labels"], pend["states"])
        cfg = self.config
        # re-cluster less often while nothing changes; every transition is still seen
        cap = max(cfg.window, cfg.recluster_every)  # doubling stops at the window length
        self.interval = min(2 * self.interval, cap) if stable else cfg.recluster_every
        step = self.interval
        if 2 * pend["trigger"] <= min(cfg.recluster_every, cfg.window):
            step = min(pend["trigger"], self.interval)  # early in a stream: at 2x, 4x, ...
        self.next_trigger = pend["trigger"] + step

    def _install(self, part: Partition, old_labels: np.ndarray,
                 states: np.ndarray | None = None) -> bool:
        """Put a partition in effect; True if its level-1 contexts are the previous ones."""
        k = part.models.n_contexts
        table, new, retired, overlap = match_ids(self.tables[0], old_labels, part.labels, k)
        returned = self._remember(table, new, retired, part, states)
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

    def _remember(self, table: IdTable, new: list[int], retired: list[int],
                  part: Partition, states: np.ndarray | None) -> list[int]:
        """Context memory (:mod:`hsmc.core.memory`): retired contexts are stored with their
        last signature; a new context that matches a stored one takes back its id (the
        table is changed in place). Returns the ids that came back. A signature is the
        context's occupancy in the window (states its transitions land in); only contexts
        that held ``MIN_REMEMBERED`` transitions are remembered (a context of an early,
        over-split partition is not worth recognizing), and a context is compared with
        the remembered ones from the first time it holds ``MIN_RECALLED`` until it holds
        ``MIN_REMEMBERED`` (a returning context's first few hundred transitions can still
        lie on the states of the phase before it, so its first likeness may be too low)."""
        if not self.config.memory or states is None:
            return []
        for cid in retired:
            sig = self.signatures.pop(cid, None)
            if sig is not None and sig.mass >= MIN_REMEMBERED:
                self.memory.store(cid, sig)
        centers = self.protos.centers
        scale, width = self._likeness()
        k, n = part.models.n_contexts, self.config.n_prototypes
        occ = np.zeros((n, k))
        ok = part.labels >= 0
        np.add.at(occ, (self.protos.dest(states[1:][ok]), part.labels[ok]), 1.0)
        sigs = {int(cid): signature(occ[:, j], centers)
                for j, cid in enumerate(table.ids) if occ[:, j].sum() >= MIN_RECALLED}
        back, before = [], self.signatures
        looks = []  # (index, id) of the young contexts no remembered one was like enough
        for j, cid in enumerate(table.ids.tolist()):
            if cid not in sigs:
                continue
            young = cid not in before or before[cid].mass < MIN_REMEMBERED
            if cid in new or young:  # the first looks at this context, while it is light
                found = self.memory.take(sigs[cid], scale, width)
                if found is None:
                    looks.append((j, cid))
                else:
                    back.append(_give_back(table, j, cid, found, sigs, new, retired))
        if looks:  # those that choose a remembered context by far, and it them
            found = self.memory.take_mutual([sigs[c] for _, c in looks], scale, width)
            for (j, cid), got in zip(looks, found, strict=True):
                if got is not None:
                    back.append(_give_back(table, j, cid, got, sigs, new, retired))
        for cid, sig in list(sigs.items()):  # a fading context keeps its best likeness
            prev = before.get(cid)
            if prev is not None and cid not in back and sig.mass < 0.8 * prev.mass and \
                    similarity(sig, prev, scale, width) >= 0.3:
                sigs[cid] = prev
        self.signatures = sigs
        return back

    def _likeness(self) -> tuple[np.ndarray, float]:
        """Feature scale and kernel width that signatures are compared in (three typical
        sample-to-prototype distances)."""
        return self.protos.scale, 3.0 * max(self.protos.typical, 1e-6)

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

    # ------------------------------------------------------------------ state
    def _new_prototypes(self) -> Discretizer:
        cfg = self.config
        return Discretizer(cfg.n_prototypes, cfg.commands, seed=cfg.seed, novelty=cfg.novelty,
                           scale_decay=1.0 - cfg.block / cfg.window,
                           clip=CLIP if cfg.robust_scale else 0.0, settle=cfg.settle,
                           follow=cfg.novelty_follow, moved_usage=cfg.moved_start)

    def state_dict(self) -> dict[str, Any]:
        """The whole state: named arrays plus ``meta``, one JSON-able record (copies).

        Derivable state (the windowed count matrix) is rebuilt on load, not stored. A
        pending re-clustering is stored as its inputs and re-submitted on load; the job is
        deterministic, so the restored learner gives exactly the estimates of the original.
        """
        a: dict[str, Any] = {}
        meta: dict[str, Any] = {
            "format": FORMAT, "config": asdict(self.config), "dims": self.dims,
            "n_samples": self.n_samples, "n_transitions": self.n_transitions,
            "n_duplicates": self.n_duplicates, "last_state": self.last_state,
            "version": self.version, "next_trigger": self.next_trigger,
            "events": self._events, "p_dup": self.p_dup, "interval": self.interval,
            "cusum": self.cusum, "expect": self.expect, "change_at": self.change_at,
            "recall_at": self.recall_at,
            "next_ids": [t.next_id for t in self.tables], "partition": None, "pending": None,
        }
        if self.protos.ready:
            for k, v in self.protos.state_dict().items():
                a[f"protos.{k}"] = v
        a["warm"] = np.vstack(self._warm) if self._warm else np.zeros((0, 0))
        a["last_rates"] = self.last_rates if self.last_rates is not None else np.zeros(0)
        a["block_x"] = np.vstack(self._block_x) if self._block_x else np.zeros((0, 0))
        a["block_s"] = (np.concatenate(self._block_s) if self._block_s
                        else np.zeros(0, np.int64))
        for k, v in self.window.state_dict().items():
            a[f"window.{k}"] = v
        a["alpha"] = self.alpha
        active = ContextMemory(capacity=len(self.signatures) + 1,
                               ids=list(self.signatures), sigs=list(self.signatures.values()))
        for name, mem in (("memory", self.memory), ("signatures", active)):
            for k, v in mem.state_dict().items():
                a[f"{name}.{k}"] = v
        if self.partition is None:
            a["marginal"] = self.marginal
        for i, t in enumerate(self.tables):
            a[f"level{i}.ids"] = t.ids
        if self.partition is not None:
            p = self.partition
            m = p.models
            a.update({"part.trans": m.trans, "part.entry": m.entry, "part.weights": m.weights,
                      "part.labels": p.labels})
            if m.follow is not None:
                a["part.follow"], a["part.near"] = m.follow, m.near
            for i, g in enumerate(p.level_maps):
                a[f"part.map{i}"] = g
            if p.embedding is not None:
                e = p.embedding
                a.update({"part.emb.values": e.values, "part.emb.vectors": e.vectors,
                          "part.emb.nodes": e.nodes})
                meta["emb_n_nodes"] = e.n_nodes
            if p.node_labels is not None:
                a["part.node_labels"] = p.node_labels
            meta["partition"] = {"switch": m.switch, "info": p.info,
                                 "n_maps": len(p.level_maps)}
        if self.pending is not None:
            pend = self.pending
            a["pending.states"], a["pending.labels"] = pend["states"], pend["labels"]
            if pend["neighbours"] is not None:
                a["pending.neighbours"] = pend["neighbours"]
            if pend.get("seeds") is not None:
                a["pending.seeds"] = pend["seeds"]
            if pend.get("motor") is not None:
                a["pending.motor"] = pend["motor"]
            meta["pending"] = {"apply_at": pend["apply_at"], "trigger": pend["trigger"],
                               "k_hint": pend["k_hint"], "recent": pend["recent"],
                               "steady": pend["steady"]}
        a = {k: np.array(v, copy=True) for k, v in a.items()}
        a["meta"] = copy.deepcopy(meta)
        return a

    def load_state(self, state: dict[str, Any]) -> None:
        """Become the learner ``state`` (from :meth:`state_dict`) describes; its config must
        be this learner's (:meth:`from_state` takes it from the state). A pending
        re-clustering is re-submitted to this learner's executor."""
        meta = state["meta"]
        cfg = _config_of(meta)
        if cfg != self.config:
            raise ValueError("the state was saved with another config (use Learner.from_state)")
        validate_state(state, cfg)  # any damage: one ValueError naming the field
        a = state
        self.dims = tuple(meta["dims"]) if meta["dims"] else None
        for key in ("n_samples", "n_transitions", "n_duplicates", "last_state", "version",
                    "next_trigger", "p_dup", "interval", "cusum", "expect", "change_at"):
            setattr(self, key, meta[key])
        self.recall_at = int(meta.get("recall_at", -1))  # older snapshots: none pending
        self._events = copy.deepcopy(meta["events"])
        self.protos = self._new_prototypes()
        if "protos.centers" in a:
            self.protos.load_state({k[7:]: v for k, v in a.items() if k.startswith("protos.")},
                                   self.dims[0])
        self._warm = [np.array(a["warm"])] if a["warm"].size else []
        rates = a.get("last_rates")  # absent in snapshots from before change channels
        self.last_rates = (np.array(rates, dtype=float) if rates is not None and rates.size
                           else None)
        self._block_x = [np.array(a["block_x"])] if a["block_x"].size else []
        self._block_s = [a["block_s"].astype(np.int64)] if a["block_s"].size else []
        self.window = TransitionWindow(cfg.window + 1)
        self.window.load_state({k: a[f"window.{k}"] for k in ("states", "labels", "total",
                                                              "points") if f"window.{k}" in a})
        self.counts = self._window_counts()
        self.alpha = a["alpha"].astype(float)
        keys = ("ids", "points", "weights", "mass")
        self.memory = ContextMemory(capacity=cfg.memory)
        self.memory.load_state({k: a[f"memory.{k}"] for k in keys})
        active = ContextMemory()
        active.load_state({k: a[f"signatures.{k}"] for k in keys})
        self.signatures = dict(zip(active.ids, active.sigs, strict=True))
        self.marginal = (a["marginal"].astype(float) if "marginal" in a
                         else np.zeros_like(self.counts))
        self.tables = [IdTable(a[f"level{i}.ids"].astype(np.int64), nxt)
                       for i, nxt in enumerate(meta["next_ids"])]
        self.partition = None
        pm = meta["partition"]
        if pm is not None:
            models = ContextModels(a["part.trans"], a["part.entry"], a["part.weights"],
                                   pm["switch"], cfg.commands, a.get("part.follow"),
                                   a.get("part.near"))
            emb = None
            if "part.emb.values" in a:
                emb = Embedding(a["part.emb.values"], a["part.emb.vectors"],
                                a["part.emb.nodes"], meta["emb_n_nodes"])
            maps = [a[f"part.map{i}"].astype(np.int64) for i in range(pm["n_maps"])]
            self.partition = Partition(models, a["part.labels"].astype(np.int64), maps, emb,
                                       a.get("part.node_labels"), copy.deepcopy(pm["info"]))
        self.pending = None
        pend = meta["pending"]
        if pend is not None:
            states = a["pending.states"].astype(np.int64)
            prev = self.partition.models if self.partition is not None else None
            nbrs = (a["pending.neighbours"].astype(np.int64) if "pending.neighbours" in a
                    else None)
            steady = bool(pend.get("steady", False))  # older snapshots: a full job
            seeds = (a["pending.seeds"].astype(np.int64) if "pending.seeds" in a else None)
            motor = (a["pending.motor"].astype(float) if "pending.motor" in a
                     else None)  # older snapshots: the job without nearly disjoint manifolds
            future = self._submit(states, pend["k_hint"], prev, nbrs, pend["recent"], steady,
                                  seeds, motor)
            self.pending = {**pend, "future": future, "states": states, "neighbours": nbrs,
                            "steady": steady, "seeds": seeds, "motor": motor,
                            "labels": a["pending.labels"].astype(np.int64)}

    @classmethod
    def from_state(cls, state: dict[str, Any], executor=None, job_map=None) -> Learner:
        """A learner in the state ``state`` (from :meth:`state_dict`), with its config."""
        lr = cls(_config_of(state["meta"]), executor=executor, job_map=job_map)
        lr.load_state(state)
        return lr

    def snapshot(self) -> bytes:
        """The whole state as ``.npz`` bytes (no pickle; see :mod:`hsmc.persist`)."""
        return persist.dumps(self.state_dict())

    @classmethod
    def from_snapshot(cls, data: bytes, executor=None, job_map=None) -> Learner:
        """A learner from :meth:`snapshot` bytes; ValueError if they are not a snapshot."""
        return cls.from_state(persist.loads(data), executor, job_map)

    def save(self, path) -> None:
        """Write the snapshot to ``path``, atomically (temp file, fsync, rename)."""
        persist.save(path, self.state_dict())

    @classmethod
    def load(cls, path, executor=None, job_map=None) -> Learner:
        """A learner from a snapshot file; ValueError naming the path if unreadable."""
        return persist.load(path, lambda state: cls.from_state(state, executor, job_map))


def _give_back(table: IdTable, j: int, cid: int, found: tuple[int, Signature],
               sigs: dict[int, Signature], new: list[int], retired: list[int]) -> int:
    """Context ``j`` of the table (id ``cid``) is the remembered one ``found``: it takes
    back the old id. Seen again for a moment (a few hundred transitions), it keeps the
    likeness it was remembered by until its new data outweighs it: else, leaving again
    before it grows, it would be too light to remember. A kept id that gives way to the
    old one is retired (said so in the events). Returns the old id."""
    old, kept = found
    table.ids[j] = old
    seen = sigs.pop(cid)
    sigs[old] = seen if seen.mass >= kept.mass else kept
    if cid not in new:
        retired.append(cid)
    return old


FORMAT = "hsmc-snapshot-1"  # the layout of state_dict(); snapshots record it


def _config_of(meta: dict[str, Any]) -> LearnerConfig:
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else None
        raise ValueError(f"not an hsmc snapshot (format {got!r})")
    try:
        return LearnerConfig(**meta["config"])
    except (TypeError, KeyError) as exc:
        raise ValueError(f"snapshot config: {exc}") from None
