"""Disjoint manifolds: contexts that share no states, found from the window's local moves.

Two walls far apart are two contingencies (at one motor angle, two readings), but a
single Markov chain over the states predicts them as well as the switching model does:
each switch is a transition the chain has seen, and held-out prediction ties. Nor does
the spectral step find them: the walls are joined by switches at every position, a
ladder, and a cut across the ladder's length is cheaper than the cut between its rails.

What sets them apart is that a switch is a jump. Moving along a manifold goes from a
state to one of its nearest prototypes; a switch lands far. With the jumps left out, the
window's states fall into connected components, one per disjoint manifold, and a
labelling by component is a candidate partition that needs no spectral step. Where the
contexts share states (walls close together, rotations, a drifting wall) the local moves
connect everything, there is one component and no candidate, so nothing changes there.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

__all__ = ["manifold_labels", "pooled"]

MIN_SHARE = 0.05  # of the window's transitions a component must hold to be a manifold
POOL_SHARE = 0.1  # of a context's transitions a manifold must hold to count as pooled in it


def manifold_labels(states: np.ndarray, neighbours: np.ndarray, n_states: int,
                    min_share: float = MIN_SHARE) -> np.ndarray | None:
    """Labels (T,) of the transitions of ``states`` (T + 1,) by the component of the
    state they land in, over the graph of local moves (to one of a state's
    ``neighbours`` (P, m)); -1 for components smaller than ``min_share``. None when fewer
    than two components are that large (one manifold, or the moves connect them)."""
    prev, cur = states[:-1], states[1:]
    if len(cur) == 0:
        return None
    local = (neighbours[prev] == cur[:, None]).any(1)
    graph = sp.coo_matrix((np.ones(int(local.sum())), (prev[local], cur[local])),
                          shape=(n_states, n_states))
    _, comp = connected_components(graph, directed=False)
    lab = comp[cur]
    share = np.bincount(lab) / len(lab)
    big = np.flatnonzero(share >= min_share)
    if len(big) < 2:
        return None
    rank = np.full(len(share), -1, dtype=np.int64)
    rank[big] = np.arange(len(big))
    return rank[lab]


def pooled(labels: np.ndarray, parts: np.ndarray, share: float = POOL_SHARE) -> int:
    """How many contexts of ``labels`` (T,) pool disjoint manifolds: hold transitions of
    two or more of ``parts`` (T,) (from :func:`manifold_labels`), each at least ``share``
    of the context's transitions. A partition that keeps the manifolds apart counts 0."""
    ok = (labels >= 0) & (parts >= 0)
    if not ok.any():
        return 0
    table = np.zeros((int(labels.max()) + 1, int(parts.max()) + 1))
    np.add.at(table, (labels[ok], parts[ok]), 1.0)
    frac = table / np.maximum(table.sum(1, keepdims=True), 1.0)
    return int(((frac >= share).sum(1) >= 2).sum())
