"""Per-sample estimates and how a block's pieces are put together.

A block of samples is filtered in segments (a partition may take effect mid-block), and
duplicate samples carry the estimate of the latest transition. These functions turn the
segments into one :class:`Estimate` whose posterior columns are the sorted union of the
level-1 context ids in effect during the block.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .jit import COMPILED, njit

__all__ = ["Estimate", "empty", "assemble", "concat"]


@dataclass(frozen=True)
class Estimate:
    """Per-sample estimates. ``posterior[:, j]`` is the probability of level-1 context
    ``context_ids[j]``; ids not in effect at a sample have probability 0. During warm-up
    states and contexts are -1 and surprise is NaN."""

    states: np.ndarray  # (n,)
    contexts: np.ndarray  # (n, n_levels)
    posterior: np.ndarray  # (n, K)
    context_ids: np.ndarray  # (K,)
    surprise: np.ndarray  # (n,) bits
    version: np.ndarray  # (n,) partition version in effect

    def __len__(self) -> int:
        return len(self.states)


def empty(n: int, n_levels: int, version: int) -> Estimate:
    """Estimates of warm-up samples: no state, no context, no surprise yet."""
    return Estimate(
        states=np.full(n, -1, dtype=np.int64),
        contexts=np.full((n, n_levels), -1, dtype=np.int64),
        posterior=np.zeros((n, 0)), context_ids=np.zeros(0, dtype=np.int64),
        surprise=np.full(n, np.nan), version=np.full(n, version, dtype=np.int64),
    )


def _columns(start_ids: np.ndarray, posts: list, n_rows: int):
    """Posterior rows of the block's transitions over the union of ids, sorted."""
    if len(posts) == 1 and posts[0][0] is start_ids:  # the common case: one partition
        order = np.argsort(start_ids)
        all_ids = start_ids[order]
        return all_ids, posts[0][1][:, order]
    all_ids = np.unique(np.concatenate([start_ids] + [ids for ids, _ in posts]))
    out = np.zeros((n_rows, len(all_ids)))
    r = 0
    for ids, post in posts:
        out[r : r + len(post)][:, np.searchsorted(all_ids, ids)] = post
        r += len(post)
    return all_ids, out


def assemble(states, move, posts, bits, vers, ctxs, start, p_dup, n_levels,
             compiled: bool = True) -> Estimate:
    """One block's estimates. ``posts`` are (ids, posteriors) per filtered segment,
    ``bits``/``vers``/``ctxs`` per transition, ``start`` the (posterior, ids, contexts,
    version) in effect before the block's first transition. The common block (one
    partition throughout, some transitions) is gathered by one compiled pass; the rest,
    and ``compiled=False``, by numpy. Both only copy values: the same bits."""
    start_alpha, start_ids = start[0], start[1]
    if (compiled and _NB_GATHER is not None and len(bits) and len(posts) == 1
            and posts[0][0] is start_ids and len(start_alpha) == len(start_ids)):
        return _assemble_compiled(states, move, posts[0][1], bits, vers, ctxs, start, p_dup)
    n = len(states)
    start_alpha, start_ids, start_ctx, start_ver = start
    all_ids, t_post = _columns(start_ids, posts, len(bits))
    post_idx = np.cumsum(move) - 1  # the latest transition at each sample
    before = post_idx < 0
    idx = np.maximum(post_idx, 0)
    if len(bits):
        posterior, contexts, version = t_post[idx], np.vstack(ctxs)[idx], vers[idx]
    else:
        posterior = np.zeros((n, len(all_ids)))
        contexts = np.zeros((n, n_levels), dtype=np.int64)
        version = np.zeros(n, dtype=np.int64)
    if before.any():
        sp = np.zeros(len(all_ids))
        if len(start_alpha):
            sp[np.searchsorted(all_ids, start_ids)] = start_alpha
        posterior[before] = sp
        contexts[before] = start_ctx
        version[before] = start_ver
    surprise = np.where(move, bits[idx] if len(bits) else 0.0, -np.log2(p_dup))
    return Estimate(states.astype(np.int64), contexts.astype(np.int64), posterior,
                    all_ids.astype(np.int64), surprise, version.astype(np.int64))


def _assemble_compiled(states, move, post, bits, vers, ctxs, start, p_dup) -> Estimate:
    start_alpha, start_ids, start_ctx, start_ver = start
    order = np.argsort(start_ids)
    ctx = ctxs[0] if len(ctxs) == 1 else np.vstack(ctxs)
    posterior, contexts, version, surprise = _NB_GATHER(
        np.asarray(move, dtype=np.bool_), post, order, np.asarray(ctx, dtype=np.int64),
        np.asarray(vers, dtype=np.int64), bits, np.asarray(start_alpha, dtype=float)[order],
        np.asarray(start_ctx, dtype=np.int64), int(start_ver), float(-np.log2(p_dup)))
    return Estimate(states.astype(np.int64), contexts, posterior,
                    start_ids[order].astype(np.int64), surprise, version)


@njit(cache=True, nogil=True)
def gather(move, post, order, ctx, vers, bits, s_post, s_ctx, s_ver, dup):  # pragma: no cover
    # Each sample takes the estimate of the latest transition at or before it (with
    # the posterior's columns put in id order); samples before the block's first
    # transition take the estimate in effect before the block. (Module level: the
    # fused per-batch kernel of :mod:`hsmc.core.fast_block` calls it.)
    n, k, m = len(move), len(order), ctx.shape[1]
    posterior = np.empty((n, k))
    contexts = np.empty((n, m), dtype=np.int64)
    version = np.empty(n, dtype=np.int64)
    surprise = np.empty(n)
    r = -1
    for i in range(n):
        if move[i]:
            r += 1
        if r < 0:
            posterior[i] = s_post
            contexts[i] = s_ctx
            version[i] = s_ver
        else:
            for j in range(k):
                posterior[i, j] = post[r, order[j]]
            contexts[i] = ctx[r]
            version[i] = vers[r]
        surprise[i] = bits[r] if move[i] else dup
    return posterior, contexts, version, surprise


_NB_GATHER = gather if COMPILED else None


def concat(parts: list[Estimate]) -> Estimate:
    """Estimates of consecutive blocks as one, over the union of context ids."""
    if len(parts) == 1:
        return parts[0]
    ids = np.unique(np.concatenate([p.context_ids for p in parts]))
    post = []
    for p in parts:
        m = np.zeros((len(p), len(ids)))
        if p.posterior.shape[1]:
            m[:, np.searchsorted(ids, p.context_ids)] = p.posterior
        post.append(m)
    return Estimate(
        np.concatenate([p.states for p in parts]),
        np.vstack([p.contexts for p in parts]), np.vstack(post), ids.astype(np.int64),
        np.concatenate([p.surprise for p in parts]),
        np.concatenate([p.version for p in parts]),
    )
