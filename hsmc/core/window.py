"""A sliding window over the duplicate-free state sequence.

The window is the single source of truth for the graphs: a ring buffer of the last W
states (and the filter's context label at each), from which state and transition count
graphs are built on demand, off the per-sample path. Memory is bounded by W and old
experience is forgotten as it falls out.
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
        self.total = 0  # states appended (since the last remap, which rebuilds the ring)

    def extend(self, states: np.ndarray, labels: np.ndarray) -> None:
        n = len(states)
        if n == 0:
            return
        if n >= self.size:
            states, labels = states[-self.size :], labels[-self.size :]
            self.total += n - self.size
            n = self.size
        idx = (self.total + np.arange(n)) % self.size
        self.states[idx] = states
        self.labels[idx] = labels
        self.total += n

    def ordered(self) -> tuple[np.ndarray, np.ndarray]:
        """States and labels in the window, oldest first."""
        n = min(self.total, self.size)
        idx = (self.total - n + np.arange(n)) % self.size
        return self.states[idx].copy(), self.labels[idx].copy()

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
        s = table[s]
        keep = np.r_[True, s[1:] != s[:-1]]
        self.load_state({"states": s[keep], "labels": lab[keep],
                         "total": np.array(int(keep.sum()))})

    @property
    def last(self) -> int:
        return int(self.states[(self.total - 1) % self.size]) if self.total else -1

    def state_dict(self) -> dict[str, np.ndarray]:
        s, lab = self.ordered()
        return {"states": s, "labels": lab, "total": np.array(self.total)}

    def load_state(self, d: dict[str, np.ndarray]) -> None:
        self.states[:] = -1
        self.labels[:] = -1
        s, lab, total = np.asarray(d["states"]), np.asarray(d["labels"]), int(d["total"])
        self.total = total - len(s)
        self.extend(s, lab)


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
