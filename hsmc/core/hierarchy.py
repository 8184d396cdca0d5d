"""Meta-states (level 2 and up): contexts grouped by how the world moves between them.

The window's context sequence, runs collapsed, is a transition graph between contexts.
Moves between two groups are compared with a null in which each move leaves a group as
often as observed and lands on any other group in proportion to how often that group is
entered. Contexts the world switches between more often than that (nearby wall
positions, say) form a meta-state of the next level; when nothing stands out the level
repeats the one below, so a world of unrelated configurations gets no spurious
hierarchy.
"""

from __future__ import annotations

import numpy as np

__all__ = ["context_flow", "agglomerate", "meta_levels"]


def context_flow(labels: np.ndarray, k: int) -> np.ndarray:
    """Counts of moves between labels (k, k) in a label sequence with runs collapsed
    (unknown labels, -1, are skipped)."""
    lab = labels[labels >= 0]
    runs = lab[np.r_[True, lab[1:] != lab[:-1]]] if len(lab) else lab
    flow = np.zeros((k, k))
    if len(runs) > 1:
        np.add.at(flow, (runs[:-1], runs[1:]), 1.0)
    return flow


def _lift(flow: np.ndarray, share: np.ndarray) -> np.ndarray:
    """Observed over null-expected moves between every pair, symmetrized. Null: a move
    out of a lands on another group b in proportion to b's share of all entries."""
    sym = flow + flow.T
    exp_ab = flow.sum(1)[:, None] * share[None, :] / np.maximum(1.0 - share[:, None], 1e-9)
    expected = exp_ab + exp_ab.T
    np.fill_diagonal(expected, np.inf)
    return sym / np.maximum(expected, 1e-9)


def agglomerate(flow: np.ndarray, threshold: float) -> np.ndarray:
    """Greedy merging of the pair with the highest lift while it exceeds ``threshold``.

    After each merge the lifts are recomputed on the merged flow, with each group's share
    of entries counted on the original flow (moves inside a merged group included): a
    group does not look rarer, and its neighbours more attractive, just because its
    internal moves stopped counting.

    Returns the group (k,) of each label, groups numbered 0..g-1 in order of their
    smallest member.
    """
    k = len(flow)
    group = np.arange(k)
    f = flow.copy()
    share = (flow.sum(0) + 1.0) / (flow.sum() + k)
    alive = list(range(k))
    while len(alive) > 1:
        lift = _lift(f[np.ix_(alive, alive)], share[alive])
        i, j = np.unravel_index(np.argmax(lift), lift.shape)
        if not lift[i, j] > threshold:
            break
        a, b = alive[i], alive[j]
        f[a] += f[b]
        f[:, a] += f[:, b]
        f[a, a] = 0.0
        f[b] = 0.0
        f[:, b] = 0.0
        share[a] += share[b]
        group[group == b] = a
        alive.remove(b)
    _, dense = np.unique(group, return_inverse=True)
    return dense.astype(np.int64)


def meta_levels(
    labels: np.ndarray, k: int, n_levels: int, threshold: float
) -> list[np.ndarray]:
    """Maps from level l to level l+1 (one array per level above the first): group of each
    level-l context among the meta-states of level l+1."""
    maps = []
    cur = labels
    for _ in range(n_levels - 1):
        g = agglomerate(context_flow(cur, k), threshold)
        maps.append(g)
        cur = np.where(cur >= 0, g[np.maximum(cur, 0)], -1)
        k = int(g.max()) + 1 if len(g) else 0
    return maps
