"""Grouping contexts: by reachability (same contingency) and into meta-states (level 2+).

Both work on the context sequence of the window (MAP labels, duplicates dropped) and
compare how often the agent moves between two groups with what the switching model's
null predicts: if the world switched uniformly, moves a -> b would occur about
``visits(a) * rate * share(b)`` times.

- Two contexts the agent moves between far more often than switches explain are one
  contingency cut in two (it reaches one from the other by its own actions): merged
  before the level-1 models are refitted. This is how k is chosen without being given.
- Contexts the world switches between more often than uniformly (nearby wall positions)
  form a meta-state of the next level; when nothing stands out the level repeats the
  one below, so a flat world does not get a spurious hierarchy.
"""

from __future__ import annotations

import numpy as np

__all__ = ["context_flow", "agglomerate", "meta_levels"]


def context_flow(labels: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Counts of moves between labels (k, k) in a label sequence with runs collapsed, and
    the number of steps spent in each label (k,)."""
    visits = np.bincount(labels[labels >= 0], minlength=k).astype(float)
    lab = labels[labels >= 0]
    runs = lab[np.r_[True, lab[1:] != lab[:-1]]] if len(lab) else lab
    flow = np.zeros((k, k))
    if len(runs) > 1:
        np.add.at(flow, (runs[:-1], runs[1:]), 1.0)
    return flow, visits


def _lift(flow: np.ndarray, visits: np.ndarray, rate: float | None) -> np.ndarray:
    """Observed over null-expected moves between every pair, symmetrized."""
    sym = flow + flow.T
    out_moves = flow.sum(1)
    share = (flow.sum(0) + 1.0) / (flow.sum() + len(flow))
    if rate is None:  # null: moves leave a group as observed, land anywhere else at random
        base = out_moves
    else:  # null: the world switches at ``rate`` per step spent in a group
        base = visits * rate
    # share of b among targets other than a
    denom = 1.0 - share[:, None]
    exp_ab = base[:, None] * share[None, :] / np.maximum(denom, 1e-9)
    expected = exp_ab + exp_ab.T
    np.fill_diagonal(expected, np.inf)
    return sym / np.maximum(expected, 1e-9)


def agglomerate(
    flow: np.ndarray, visits: np.ndarray, threshold: float, *, rate: float | None = None
) -> np.ndarray:
    """Greedy merging of the pair with the highest lift while it exceeds ``threshold``.

    Returns group index (k,) per label, groups numbered 0..g-1 by first appearance.
    """
    k = len(flow)
    group = np.arange(k)
    f, v = flow.copy(), visits.copy()
    alive = list(range(k))
    while len(alive) > 1:
        sub = np.ix_(alive, alive)
        lift = _lift(f[sub], v[alive], rate)
        i, j = np.unravel_index(np.argmax(lift), lift.shape)
        if not lift[i, j] > threshold:
            break
        a, b = alive[i], alive[j]
        f[a] += f[b]
        f[:, a] += f[:, b]
        f[a, a] = 0.0
        f[b] = 0.0
        f[:, b] = 0.0
        v[a] += v[b]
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
        flow, visits = context_flow(cur, k)
        g = agglomerate(flow, visits, threshold)
        maps.append(g)
        cur = np.where(cur >= 0, g[np.maximum(cur, 0)], -1)
        k = int(g.max()) + 1 if len(g) else 0
    return maps
