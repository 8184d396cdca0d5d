"""The learner's usual batch in one compiled pass.

Between re-clusterings almost every batch is alike: one partition in effect throughout,
no job due, taking effect or looking at the context memory, so the batch's transitions
are one segment. The general path (:meth:`hsmc.core.learner.Learner._block`) takes that
segment a step at a time, each step a few numpy calls or one compiled kernel: the
transitions, their jump routes, the context filter, the contexts of every level, the
change detector's CUSUM, the window's counts and ring, the per-sample estimates. About
forty calls of a few microseconds each, most of the time of a batch of 100 between jobs.

Here they are one kernel call. Every step is the general path's own kernel (the filter's
``chain``/``chain_follow``, the routes' ``_jumps``, the CUSUM's ``walk``, the counts'
``shift``, the estimates' ``gather``) or a loop that only copies, counts integers or
takes an ``argmax``, on the same values in the same order: the estimates and every piece
of the learner's state keep their bits (``tests/core/test_fast_block.py`` runs both
paths side by side). Any other batch (no partition yet, a job due inside it, a landing
model, the window's samples not kept as the config says) takes the general path, and so
does every batch when numba is missing.
"""

from __future__ import annotations

import numpy as np

from .estimate import Estimate, gather
from .jit import COMPILED, njit
from .kernels import shift, walk
from .recursion import _underflow, flat_rows
from .recursion_kernels import chain, chain_follow
from .succession import _jumps

__all__ = ["FastBlock", "DONE", "SKIP", "UNDERFLOW"]

DONE, SKIP, UNDERFLOW = 0, 1, 2  # the kernel's status: handled, not its batch, underflow
LN2 = float(np.log(2.0))  # the tracker's nats -> bits, as ``track`` divides by it


@njit(cache=True, nogil=True)
def _contexts(post_row, ids, maps, out):  # pragma: no cover - compiled
    # Learner._contexts_of for one posterior row, into ``out``: its argmax, lifted
    # level by level
    cur = np.argmax(post_row)
    out[0] = ids[0, cur]
    for lv in range(1, ids.shape[0]):
        cur = maps[lv - 1, cur]
        out[lv] = ids[lv, cur]


@njit(cache=True, nogil=True)
def _moves(prevs, states):  # pragma: no cover - compiled
    # np.flatnonzero(states != prevs)
    n = 0
    for i in range(len(states)):
        n += states[i] != prevs[i]
    mv = np.empty(n, np.int64)
    n = 0
    for i in range(len(states)):
        if states[i] != prevs[i]:
            mv[n] = i
            n += 1
    return mv


@njit(cache=True, nogil=True)
def _append(counts, ring_states, ring_labels, ring_points, total, cur, labels, x, mv,
            commands, keep_points):  # pragma: no cover - compiled
    # Learner._append: the window's counts shifted (the pairs that fall out of the ring,
    # the pairs the new states make), then the ring written; returns the new total
    size, m = len(ring_states), len(cur)
    have = min(total, size)
    first = ring_states[(total - 1) % size] if total > 0 else -1
    drop = max(have + m - size, 0)
    rows_out, cols_out = np.empty(drop, np.int64), np.empty(drop, np.int64)
    for i in range(drop):
        rows_out[i] = ring_states[(total - have + i) % size]
        cols_out[i] = ring_states[(total - have + i + 1) % size] // commands
    lead = 1 if first >= 0 else 0
    rows_in, cols_in = np.empty(m - 1 + lead, np.int64), np.empty(m - 1 + lead, np.int64)
    for i in range(m - 1 + lead):
        rows_in[i] = first if (lead and i == 0) else cur[i - lead]
        cols_in[i] = cur[i + 1 - lead] // commands
    shift(counts, rows_out, cols_out, rows_in, cols_in)
    for t in range(m):
        pos = (total + t) % size
        ring_states[pos] = cur[t]
        ring_labels[pos] = labels[t]
        if keep_points:
            for j in range(x.shape[1]):
                ring_points[pos, j] = x[mv[t], j]
    return total + m


@njit(cache=True, nogil=True)
def batch(last, states, x, trans, entry, weights, follows, flat, near, routed, switch,
          alpha, commands, ids, maps, order, watching, level, expect, slack, threshold,
          p_bits, dup_bits, version, room, counts, ring_states, ring_labels,
          ring_points, keep_points, total):  # pragma: no cover - compiled
    """One segment of the general path's ``_block`` loop, start to end (see the module;
    ``last``: the state before the batch). Returns (status, posterior, contexts,
    version, surprise, alpha, level, hit, total); nothing is written unless the status
    is DONE."""
    n, n_levels = len(states), ids.shape[0]
    prevs = np.empty(n, np.int64)
    prevs[0] = last
    prevs[1:] = states[:-1]
    mv = _moves(prevs, states)
    m = len(mv)
    # what a batch that is not DONE returns in place of the estimates (no rows)
    none_f, none_i = np.empty((0, len(order))), np.empty((0, n_levels), np.int64)
    none_v, none_s = np.empty(0, np.int64), np.empty(0)
    if m == 0 or m > room or m >= len(ring_states):
        return SKIP, none_f, none_i, none_v, none_s, alpha, level, -1, total
    prev, cur = np.empty(m, np.int64), np.empty(m, np.int64)
    for t in range(m):
        prev[t], cur[t] = prevs[mv[t]], states[mv[t]]
    dest = cur // commands if commands > 1 else cur
    if routed:  # ContextModels.routes, then filter_chain's compiled call
        src = prev // commands if commands > 1 else prev
        out, logz, bad = chain_follow(trans, entry, follows, flat, _jumps(src, dest, near),
                                      switch, prev, dest, alpha)
    else:
        out, logz, bad = chain(trans, entry, weights, switch, prev, dest, alpha)
    if bad >= 0:
        return UNDERFLOW, none_f, none_i, none_v, none_s, alpha, level, -1, total
    lp = logz / LN2  # track's log2
    ctx = np.empty((m, n_levels), np.int64)
    for t in range(m):
        _contexts(out[t], ids, maps, ctx[t])
    hit = -1
    if watching:
        level, hit = walk(level, lp, expect, slack, threshold)
    bits = np.empty(m)
    for t in range(m):
        bits[t] = -lp[t] - p_bits
    total = _append(counts, ring_states, ring_labels, ring_points, total, cur, ctx[:, 0],
                    x, mv, commands, keep_points)
    move = states != prevs
    vers = np.full(m, version, np.int64)
    s_post = np.empty(len(order))
    for j in range(len(order)):
        s_post[j] = alpha[order[j]]
    s_ctx = np.empty(n_levels, np.int64)
    _contexts(alpha, ids, maps, s_ctx)
    post, ctx_out, vers_out, surprise = gather(move, out, order, ctx, vers, bits, s_post,
                                               s_ctx, version, dup_bits)
    return DONE, post, ctx_out, vers_out, surprise, out[m - 1].copy(), level, hit, total


def _packed(arrays: list[np.ndarray]) -> np.ndarray:
    """Arrays of unequal lengths as the rows of one, padded with -1."""
    width = max([len(a) for a in arrays] + [1])
    out = np.full((len(arrays), width), -1, dtype=np.int64)
    for i, a in enumerate(arrays):
        out[i, : len(a)] = a
    return out


class FastBlock:
    """The learner's side of :func:`batch` (a mixin of :class:`hsmc.core.learner.Learner`,
    whose fields it reads and writes as ``_block`` does)."""

    _fast_key: tuple = (None,)  # the partition and id tables the arrays are of
    _fast_tables: tuple = ()
    _fast_dup: tuple = (None, 0.0, 0.0)  # p_dup, and its two surprises in bits

    def _fast_inputs(self) -> tuple:
        """The partition's arrays as the kernel takes them, built once per partition and
        id tables (held, so ``is`` compares them: a freed table's id could be reused),
        with the config's constants."""
        part, key = self.partition, self._fast_key
        if key[0] is part and all(t.ids is k for t, k in zip(self.tables, key[1:], strict=False)):
            return self._fast_tables
        tables = [t.ids for t in self.tables]
        models, cfg = part.models, self.config
        routed = models.follow is not None
        follows = models.follows if routed else np.zeros((1, 1, 1))
        order = np.argsort(tables[0])
        self._fast_tables = (
            _packed(tables), _packed(part.level_maps), order, tables[0][order].astype(np.int64),
            np.ascontiguousarray(follows, dtype=float), flat_rows(follows),
            (np.ascontiguousarray(models.near, dtype=np.int64) if routed
             else np.zeros((1, 1), np.int64)), routed, float(models.switch),
            int(cfg.commands), float(cfg.change_slack), float(cfg.change_threshold),
            np.zeros((1, 1)))
        self._fast_key = (part, *tables)
        return self._fast_tables

    def _dup_bits(self) -> tuple[float, float]:
        """log2(1 - p_dup) and -log2(p_dup), the surprises of a move and a duplicate: as
        ``_block`` computes them, once per value of p_dup (it changes at block ends)."""
        if self._fast_dup[0] != self.p_dup:
            self._fast_dup = (self.p_dup, float(np.log2(1.0 - self.p_dup)),
                              float(-np.log2(self.p_dup)))
        return self._fast_dup[1], self._fast_dup[2]

    def _fast_block(self, x: np.ndarray, states: np.ndarray) -> Estimate | None:
        """The batch through :func:`batch`, or None when it is not the usual batch (the
        general path then runs, from the same state)."""
        cfg, win, part = self.config, self.window, self.partition
        if (not COMPILED or part is None or part.models.landing is not None
                or self.pending or 0 <= self.recall_at <= self.n_transitions
                or self.n_transitions >= self.next_trigger
                or (win.points is not None) != cfg.rereads
                or len(self.alpha) != len(self.tables[0].ids)):
            return None
        (ids, maps, order, sorted_ids, follows, flat, near, routed, switch, commands, slack,
         threshold, no_points) = self._fast_inputs()
        models = part.models
        watching = self.watching
        p_bits, dup_bits = self._dup_bits()
        status, post, ctx, vers, surprise, alpha, level, hit, total = batch(
            self.last_state, states, x, models.trans, models.entry, models.weights, follows,
            flat, near, routed, switch, self.alpha, commands, ids, maps, order, watching,
            float(self.cusum), float(self.expect), slack, threshold, p_bits, dup_bits,
            self.version, self.earliest_trigger - self.n_transitions, self.counts,
            win.states, win.labels, no_points if win.points is None else win.points,
            win.points is not None, win.total)
        if status == SKIP:
            return None
        if status == UNDERFLOW:
            raise _underflow()
        m = int(total) - win.total
        win.total = int(total)
        self.alpha = alpha
        if watching:
            self._watched(float(level), int(hit))
        self.n_transitions += m
        self._close_batch(x, states, m)
        return Estimate(states.astype(np.int64), ctx, post, sorted_ids.copy(), surprise, vers)
