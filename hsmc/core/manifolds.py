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

Nearly disjoint manifolds. A handful of local moves can join two walls into one
component (where their curves pass near each other: 8 of 524 switches at sigma_m 0.25
in translate2), and then the spectral step is left alone with the ladder; when the
motor walk is slow its slowest mode is the motor position itself, and at k = 2 the cut
falls across the ladder (translate2 at sigma_m 0.25: the two halves of the heading
range, ARI 0.0). Given the prototypes' motor coordinates, a component is therefore cut
further along the slow eigenvectors of its local-move graph, where a cut is crossed by
almost no local move (conductance <= ``NEAR_CUT``; the walls' cuts measured 0.000-0.028,
a single wall's best cut 0.025-0.048) and, what a manifold boundary means, both sides
cover the same motor positions (two readings at one angle). A cut across the heading
range separates motor positions and is never taken, however slow the walk.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

__all__ = ["manifold_labels", "near_parts", "pooled"]

MIN_SHARE = 0.05  # of the window's transitions a component must hold to be a manifold
NEAR_CUT = 0.03  # conductance in the local-move graph under which a cut splits a component
# (the default of LearnerConfig.near_cut)
OVERLAP = 0.5  # share of each side's visits inside the other side's motor range
MAX_DENSE = 1000  # states of a component beyond which it is not cut (dense eigenvectors)
CUT_VECTORS = 3  # slow eigenvectors whose sweep cuts are tried at each bisection
POOL_SHARE = 0.1  # of a context's transitions a manifold must hold to count as pooled in it


def manifold_labels(states: np.ndarray, neighbours: np.ndarray, n_states: int,
                    min_share: float = MIN_SHARE, motor: np.ndarray | None = None,
                    cut: float = NEAR_CUT) -> np.ndarray | None:
    """Labels (T,) of the transitions of ``states`` (T + 1,) by the component of the
    state they land in, over the graph of local moves (to one of a state's
    ``neighbours`` (P, m)); -1 for components smaller than ``min_share``. None when fewer
    than two components are that large (one manifold, or the moves connect them).
    ``motor`` (P, dm): the states' motor coordinates; given, components are also cut
    where they are nearly disjoint manifolds (:func:`near_parts`, conductance <= ``cut``)."""
    prev, cur = states[:-1], states[1:]
    if len(cur) == 0:
        return None
    local = (neighbours[prev] == cur[:, None]).any(1)
    graph = sp.coo_matrix((np.ones(int(local.sum())), (prev[local], cur[local])),
                          shape=(n_states, n_states))
    _, comp = connected_components(graph, directed=False)
    if motor is not None:
        visits = np.bincount(cur, minlength=n_states).astype(float)
        comp = near_parts(comp, graph, motor, visits, min_share * len(cur), cut)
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


def near_parts(comp: np.ndarray, graph: sp.spmatrix, motor: np.ndarray, visits: np.ndarray,
               min_visits: float, cut: float = NEAR_CUT) -> np.ndarray:
    """Component labels (P,) with each component cut, recursively, where it is two
    nearly disjoint manifolds: a sweep cut along one of its local-move graph's slow
    eigenvectors with conductance <= ``cut``, both sides visited ``min_visits`` times or
    more, and each side's visits mostly (``OVERLAP``) within the other's motor range."""
    sym = graph.tocsr()
    sym = (sym + sym.T).tocsr()
    out = np.full(len(comp), -1, dtype=np.int64)
    parts: list[np.ndarray] = []
    for c in range(int(comp.max()) + 1):
        parts.extend(_bisect(np.flatnonzero(comp == c), sym, motor, visits, min_visits, cut))
    for i, members in enumerate(sorted(parts, key=lambda m: int(m.min()))):
        out[members] = i
    return out


def _bisect(members, sym, motor, visits, min_visits, cut) -> list[np.ndarray]:
    if visits[members].sum() < 2 * min_visits or not 4 <= len(members) <= MAX_DENSE:
        return [members]
    best = None
    for phi, side in _sweep_cuts(sym[members][:, members].toarray()):
        s_a, s_b = members[side], members[~side]
        if (phi <= cut and (best is None or phi < best[0])
                and min(visits[s_a].sum(), visits[s_b].sum()) >= min_visits
                and _overlap(motor, visits, s_a, s_b) >= OVERLAP):
            best = (phi, side)
    if best is None:
        return [members]
    side = best[1]
    return (_bisect(members[side], sym, motor, visits, min_visits, cut)
            + _bisect(members[~side], sym, motor, visits, min_visits, cut))


def _sweep_cuts(a: np.ndarray) -> list[tuple[float, np.ndarray]]:
    """For each of the ``CUT_VECTORS`` slowest non-trivial eigenvectors of the
    normalized graph ``a`` (n, n), the prefix of its order with the lowest conductance
    (local moves across over the smaller side's volume): (conductance, boolean side),
    the side the smaller one; states without local moves are on the larger side."""
    deg = a.sum(1)
    live = np.flatnonzero(deg > 0)
    if len(live) < 4:
        return []
    sub, d = a[np.ix_(live, live)], deg[live]
    inv = 1.0 / np.sqrt(d)
    _, vec = np.linalg.eigh(inv[:, None] * sub * inv[None, :])
    vol, sides = d.sum(), []
    for j in range(2, min(CUT_VECTORS + 1, len(live) - 1) + 1):
        order = np.argsort(vec[:, -j] * inv, kind="stable")
        inner = np.cumsum(np.cumsum(sub[np.ix_(order, order)], axis=0), axis=1).diagonal()
        vs = np.cumsum(d[order])
        phi = (vs - inner)[:-1] / np.minimum(vs[:-1], vol - vs[:-1])
        i = int(np.argmin(phi))
        side = np.zeros(len(a), dtype=bool)
        small = order[: i + 1] if vs[i] <= vol / 2 else order[i + 1:]
        side[live[small]] = True
        sides.append((float(phi[i]), side))
    return sides


def _overlap(motor: np.ndarray, visits: np.ndarray, s_a: np.ndarray, s_b: np.ndarray) -> float:
    """The smaller of: the share of A's visits inside B's central motor range (its
    visit-weighted 10-90 % quantiles, per motor dimension), and B's inside A's."""
    return min(_inside(motor, visits, s_a, _box(motor, visits, s_b)),
               _inside(motor, visits, s_b, _box(motor, visits, s_a)))


def _box(motor, visits, members):
    lo, hi = [], []
    for dim in range(motor.shape[1]):
        x = motor[members, dim]
        order = np.argsort(x, kind="stable")
        cdf = np.cumsum(visits[members][order])
        cdf /= max(cdf[-1], 1e-12)
        lo.append(x[order][min(np.searchsorted(cdf, 0.1), len(x) - 1)])
        hi.append(x[order][min(np.searchsorted(cdf, 0.9), len(x) - 1)])
    return np.array(lo), np.array(hi)


def _inside(motor, visits, members, box) -> float:
    lo, hi = box
    w = visits[members]
    hit = ((motor[members] >= lo) & (motor[members] <= hi)).all(1)
    return float(w[hit].sum() / max(w.sum(), 1e-12))
