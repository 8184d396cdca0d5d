"""A sliding window over the duplicate-free state sequence.

The window is the single source of truth for the graphs: a ring buffer of the last W
states (the filter's context label at each, and the sample that made it), from which
state and transition count graphs are built on demand, off the per-sample path. Memory is
bounded by W and old experience is forgotten as it falls out. Keeping the samples lets
the window be re-read when the vocabulary grows: a region seen before it had prototypes
of its own is then described in the same states as what is seen after.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["TransitionWindow", "state_graph", "transition_graph"]


class TransitionWindow:
    """Ring buffer of the last ``size`` duplicate-free states."""

    def __init__(self, size: int) -> None:
        self.size = int(size)
        self.states = np.full(self.size, -1, dtype=np.int64)
        self.labels = np.full(self.size, -1, dtype=np.int64)
        self.points: np.ndarray | None = None  # (size, d) samples, from the first extend
        self.total = 0  # states appended (since the last remap, which rebuilds the ring)

    def extend(self, states: np.ndarray, labels: np.ndarray,
               points: np.ndarray | None = None) -> None:
        """Append states with their labels and (when the window keeps them) samples."""
        n = len(states)
        if n == 0:
            return
        if points is not None and self.points is None and not self.total:
            self.points = np.zeros((self.size, points.shape[1]))
        if (points is None) != (self.points is None):
            raise ValueError("a window keeps the samples of all its states or of none")
        if n >= self.size:
            states, labels = states[-self.size :], labels[-self.size :]
            points = points[-self.size :] if points is not None else None
            self.total += n - self.size
            n = self.size
        idx = (self.total + np.arange(n)) % self.size
        self.states[idx] = states
        self.labels[idx] = labels
        if points is not None:
            self.points[idx] = points
        self.total += n

    def _order(self) -> np.ndarray:
        n = min(self.total, self.size)
        return (self.total - n + np.arange(n)) % self.size

    def ordered(self) -> tuple[np.ndarray, np.ndarray]:
        """States and labels in the window, oldest first."""
        idx = self._order()
        return self.states[idx].copy(), self.labels[idx].copy()

    def ordered_points(self) -> np.ndarray | None:
        """The samples of the window's states, oldest first (None if not kept)."""
        return None if self.points is None else self.points[self._order()].copy()

    def oldest(self, n: int) -> np.ndarray:
        """The n oldest states in the window (no copy of the rest)."""
        have = min(self.total, self.size)
        n = min(n, have)
        idx = (self.total - have + np.arange(n)) % self.size
        return self.states[idx]

    def remap(self, mapping: dict[int, int]) -> None:
        """Rename states in the window (``old -> new``), e.g. a prototype that moved away
        hands its past occurrences to the prototype that now covers its old place; runs
        of one state this creates are collapsed, as the stream's duplicates are."""
        if not mapping or not self.total:
            return
        s, lab = self.ordered()
        table = np.arange(max(int(s.max()), *mapping) + 1)
        for a, b in mapping.items():
            table[a] = b
        self._rebuild(table[s], lab, self.ordered_points())

    def reclassify(self, classify) -> None:
        """Re-read the window's samples with ``classify`` (samples -> states), e.g. after
        prototypes moved to novel regions: what was seen there before they came is
        described in the new states too, so a context that appeared recently is one
        context in the graphs, not an early and a late one. Runs of one state are
        collapsed, as the stream's duplicates are."""
        if self.points is None or not self.total:
            return
        pts = self.ordered_points()
        self._rebuild(np.asarray(classify(pts), dtype=np.int64), self.ordered()[1], pts)

    def _rebuild(self, s: np.ndarray, lab: np.ndarray, pts: np.ndarray | None) -> None:
        keep = np.r_[True, s[1:] != s[:-1]]
        d = {"states": s[keep], "labels": lab[keep], "total": np.array(int(keep.sum()))}
        if pts is not None:
            d["points"] = pts[keep]
        self.load_state(d)

    @property
    def last(self) -> int:
        return int(self.states[(self.total - 1) % self.size]) if self.total else -1

    def state_dict(self) -> dict[str, np.ndarray]:
        s, lab = self.ordered()
        out = {"states": s, "labels": lab, "total": np.array(self.total)}
        if self.points is not None:
            out["points"] = self.ordered_points()
        return out

    def load_state(self, d: dict[str, np.ndarray]) -> None:
        self.states[:] = -1
        self.labels[:] = -1
        s, lab, total = np.asarray(d["states"]), np.asarray(d["labels"]), int(d["total"])
        pts = d.get("points")
        self.points = None if pts is None else np.zeros((self.size, np.shape(pts)[1]))
        self.total = total - len(s)
        self.extend(s, lab, None if pts is None else np.asarray(pts, dtype=float))


def state_graph(states: np.ndarray, n_states: int) -> sp.csr_matrix:
    """Counts C[i, j] of transitions i -> j in a duplicate-free state sequence."""
    ones = np.ones(len(states) - 1)
    return sp.csr_matrix((ones, (states[:-1], states[1:])), shape=(n_states, n_states))


def transition_graph(states: np.ndarray, n_states: int) -> tuple[sp.csr_matrix, np.ndarray]:
    """The paper's transitions-as-states graph: nodes are observed transitions (i, j),
    edges (i, j) -> (j, k). Returns the node count graph and, for each transition of the
    sequence, its node index (so node labels map back onto the stream)."""
    pair = states[:-1] * n_states + states[1:]
    _, node = np.unique(pair, return_inverse=True)
    m = int(node.max()) + 1 if len(node) else 0
    ones = np.ones(max(len(node) - 1, 0))
    g = sp.csr_matrix((ones, (node[:-1], node[1:])), shape=(m, m))
    return g, node
