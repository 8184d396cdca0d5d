"""Likelihood tracking: the causal posterior over contexts, one transition at a time.

Each context's model predicts the next state; the filter combines those predictions with
a sticky switching prior learnt by EM. The estimate for a transition uses only that
transition and the ones before it. Before the first partition a single marginal model
(the window's own transition counts) provides the surprise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from .contexts import ContextModels
from .recursion import filter_chain, forward

__all__ = ["track", "remap_posterior", "IdTable", "match_ids", "local_index"]


def local_index(ids: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Position of each label in ``ids`` (-1 where it is not there), vectorized."""
    ids = np.asarray(ids, dtype=np.int64)
    labels = np.asarray(labels, dtype=np.int64)
    if len(ids) == 0:
        return np.full(len(labels), -1, dtype=np.int64)
    order = np.argsort(ids)
    pos = np.searchsorted(ids, labels, sorter=order)
    pos = np.minimum(pos, len(ids) - 1)
    found = order[pos]
    return np.where(ids[found] == labels, found, -1).astype(np.int64)


def track(models: ContextModels, alpha: np.ndarray, prev: np.ndarray, cur: np.ndarray,
          compiled: bool = True):
    """Filter the transitions prev -> cur. Returns posteriors (T, k), log2 predictive
    probabilities (T,) and the final posterior. The factors are gathered inside the
    compiled recursion (:func:`~hsmc.core.recursion.filter_chain`), bit-identical to
    filtering ``models.factors(prev, cur)``; ``compiled=False`` is the numpy reference.
    With commands a row ``cur`` lands in state ``cur // commands``, as in ``factors``."""
    dest = cur // models.commands if models.commands > 1 else cur
    if models.landing is not None:  # the switch's landing depends on the state left
        routes = models.routes(prev, cur)  # one jump route, for the factors and filter
        post, logz = forward(*models.factors(prev, cur, None if routes is None else routes[1]),
                             alpha, routes)
        last = post[-1] if len(post) else alpha
        return post, logz / np.log(2.0), last
    post, logz = filter_chain(models.trans, models.entry, models.weights, models.switch,
                              prev, dest, alpha, compiled, models.routes(prev, cur))
    last = post[-1] if len(post) else alpha
    return post, logz / np.log(2.0), last


def remap_posterior(alpha: np.ndarray, overlap: np.ndarray, floor: float = 1e-3) -> np.ndarray:
    """Carry the posterior over old contexts onto new ones through their window overlap
    (rows: old, cols: new)."""
    k_new = overlap.shape[1]
    if len(alpha) == 0 or overlap.sum() == 0:
        return np.full(k_new, 1.0 / k_new)
    rows = overlap / np.maximum(overlap.sum(1, keepdims=True), 1e-12)
    out = alpha @ rows + floor
    return out / out.sum()


@dataclass
class IdTable:
    """Stable ids of one level: ``ids[local]`` is the public id of local context ``local``."""

    ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    next_id: int = 0


def _sizes_since(old_local: np.ndarray, new_labels: np.ndarray, ok: np.ndarray, k_old: int,
                 k_new: int) -> np.ndarray:
    """(k_old, k_new) each new context's transitions (``ok``: where the old one is known
    too) from each old context's first transition in the window on."""
    first = np.full(k_old, len(old_local))
    pos = np.flatnonzero(old_local >= 0)
    np.minimum.at(first, old_local[pos], pos)
    out = np.zeros((k_old, k_new))
    for i in range(k_old):
        tail = new_labels[first[i]:][ok[first[i]:]]
        out[i] = np.bincount(tail, minlength=k_new)[:k_new]
    return out


def match_ids(
    table: IdTable, old_labels: np.ndarray, new_labels: np.ndarray, k_new: int,
    min_jaccard: float = 0.3,
) -> tuple[IdTable, list[int], list[int], np.ndarray]:
    """Match a new partition to the previous one by overlap on the same window
    transitions. A persisting context keeps its id, others get fresh ids.

    An old context is judged only on the transitions since its first one in the window:
    a context born after a change, whose configuration's earlier transitions carry the
    ids in effect before it existed, is not diluted by them when the next partition
    gives it those transitions too (it kept its id instead of getting a new one).

    ``old_labels`` are public ids (-1 unknown), ``new_labels`` local indices, both in
    window order (oldest first).
    Returns the new table, the new ids, the retired ids, and the overlap matrix
    (old local x new local) for carrying the posterior over.
    """
    k_old = len(table.ids)
    old_local = local_index(table.ids, old_labels)
    ok = (old_local >= 0) & (new_labels >= 0)
    overlap = np.zeros((k_old, k_new))
    np.add.at(overlap, (old_local[ok], new_labels[ok]), 1.0)
    ids = np.full(k_new, -1, dtype=np.int64)
    if k_old:
        r, c = linear_sum_assignment(-overlap)
        size_old = overlap.sum(1)
        size_new = _sizes_since(old_local, new_labels, ok, k_old, k_new)
        for i, j in zip(r, c, strict=True):
            union = size_old[i] + size_new[i, j] - overlap[i, j]
            if union > 0 and overlap[i, j] / union >= min_jaccard:
                ids[j] = table.ids[i]
    nxt = table.next_id
    new = []
    for j in range(k_new):
        if ids[j] < 0:
            ids[j] = nxt
            new.append(nxt)
            nxt += 1
    retired = sorted(set(table.ids.tolist()) - set(ids.tolist()))
    return IdTable(ids, nxt), new, retired, overlap
