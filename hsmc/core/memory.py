"""Context memory: contexts that left the window, kept so the learner knows them again.

A context is remembered by where it lives in the sensorimotor space: the raw coordinates
of the prototypes that carry most of its occupancy, with their weights (its signature).
Coordinates, not state indices, because prototypes move to new regions while a context
is away. When a re-clustering brings a context that matches no current one, its
signature is compared with the remembered ones (a normalized Gaussian-kernel overlap of
the two weighted point sets, in the current feature scale); the best match above
``threshold`` gives it back its old id. The memory is bounded: the context away the
longest is forgotten first.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Signature", "ContextMemory", "Taken", "density", "signature", "similarity"]

N_POINTS = 32  # prototypes kept per signature
LOOSE = 0.4  # least likeness of a young context and a remembered one that choose each other
MARGIN = 2.0  # ... times the likeness of any other pairing of either


@dataclass(frozen=True)
class Signature:
    points: np.ndarray  # (m, d) raw coordinates
    weights: np.ndarray  # (m,) summing to 1
    mass: float = 0.0  # window transitions the context held when this was taken


def signature(entry: np.ndarray, centers: np.ndarray, n_points: int = N_POINTS) -> Signature:
    """The heaviest ``n_points`` prototypes of one context's occupancy ``entry`` (P,)."""
    top = np.argsort(-entry, kind="stable")[:n_points]
    top = top[entry[top] > 0]
    w = entry[top] / max(float(entry[top].sum()), 1e-300)
    return Signature(np.array(centers[top], dtype=float), w, float(entry.sum()))


def _gram(at: np.ndarray, points: np.ndarray, scale: np.ndarray, width: float) -> np.ndarray:
    """(n, m) Gaussian kernel between the points ``at`` and ``points``, in ``scale``."""
    d2 = (((at[:, None, :] - points[None, :, :]) / scale) ** 2).sum(-1)
    return np.exp(-d2 / (2.0 * width * width))


def _kernel(a: Signature, b: Signature, scale: np.ndarray, width: float) -> float:
    return float(a.weights @ _gram(a.points, b.points, scale, width) @ b.weights)


def density(sig: Signature, at: np.ndarray, scale: np.ndarray, width: float) -> np.ndarray:
    """Kernel density of a signature at the points ``at`` (n, d), 1.0 on a point that
    carries all of its weight: how much of the context lives there."""
    return _gram(at, sig.points, scale, width) @ sig.weights


def similarity(a: Signature, b: Signature, scale: np.ndarray, width: float) -> float:
    """Kernel overlap of two signatures, 1.0 for identical ones, ~0 for disjoint ones."""
    ab = _kernel(a, b, scale, width)
    return ab / max(np.sqrt(_kernel(a, a, scale, width) * _kernel(b, b, scale, width)), 1e-300)


Taken = tuple[int, Signature, int]  # a remembered context: id, signature, when it left


@dataclass
class ContextMemory:
    """Remembered level-1 contexts by public id, oldest first."""

    capacity: int = 32
    threshold: float = 0.6
    ids: list[int] = field(default_factory=list)
    sigs: list[Signature] = field(default_factory=list)
    retired_at: list[int] = field(default_factory=list)  # transition it left (0: unknown)

    def __post_init__(self) -> None:  # one time per id (0 where none was given)
        self.retired_at = (list(self.retired_at) + [0] * len(self.ids))[: len(self.ids)]

    def store(self, cid: int, sig: Signature, at: int = 0) -> None:
        if cid in self.ids:
            self._drop(self.ids.index(cid))
        self.ids.append(int(cid))
        self.sigs.append(sig)
        self.retired_at.append(int(at))
        while len(self.ids) > self.capacity:
            self._drop(0)

    def _drop(self, i: int) -> None:
        del self.ids[i], self.sigs[i], self.retired_at[i]

    def recall(self, sig: Signature, scale: np.ndarray, width: float) -> int | None:
        """The remembered id most similar to ``sig`` (removed from memory), if any is
        similar enough."""
        found = self.take(sig, scale, width)
        return None if found is None else found[0]

    def take(self, sig: Signature, scale: np.ndarray, width: float) -> Taken | None:
        """As :meth:`recall`, with the signature the id was remembered by and when it
        left."""
        if not self.ids:
            return None
        sims = [similarity(sig, s, scale, width) for s in self.sigs]
        best = int(np.argmax(sims))
        if sims[best] < self.threshold:
            return None
        return self._pop(best)

    def _pop(self, i: int) -> Taken:
        out = (self.ids[i], self.sigs[i], self.retired_at[i])
        self._drop(i)
        return out

    def take_mutual(self, sigs: list[Signature], scale: np.ndarray, width: float,
                    low: float = LOOSE, margin: float = MARGIN) -> list[Taken | None]:
        """For contexts :meth:`take` found nothing for: the remembered id of each that it
        and that id choose each other by far (likeness at least ``low``, and ``margin``
        times that of every other pairing of either), removed from memory; None for the
        others. A returning context's first few hundred transitions give a noisy
        signature (translate5-return seed 4, the job 1 900 samples after the return:
        0.49 to its own memory, 0.11 to the other, while the other returning wall took
        its id at 0.66), and waiting for a look above ``threshold`` renames it one job
        later; a new context far from everything remembered still gets a new id."""
        out: list[tuple[int, Signature] | None] = [None] * len(sigs)
        if not sigs or not self.ids:
            return out
        sims = np.array([[similarity(a, b, scale, width) for b in self.sigs] for a in sigs])
        picked = []
        for i, m in zip(*np.unravel_index(np.argsort(-sims, axis=None, kind="stable"),
                                          sims.shape), strict=True):
            s = sims[i, m]
            if s < low:
                break
            rival = max(np.delete(sims[i], m).max(initial=0.0),
                        np.delete(sims[:, m], i).max(initial=0.0))
            if s >= margin * rival and all(i != a and m != b for a, b in picked):
                picked.append((int(i), int(m)))
        for i, m in picked:
            out[i] = (self.ids[m], self.sigs[m], self.retired_at[m])
        for m in sorted((m for _, m in picked), reverse=True):
            self._drop(m)
        return out

    def state_dict(self) -> dict[str, np.ndarray]:
        m = len(self.ids)
        d = self.sigs[0].points.shape[1] if m else 0
        pts = np.zeros((m, N_POINTS, d))
        w = np.zeros((m, N_POINTS))
        for i, s in enumerate(self.sigs):
            pts[i, : len(s.weights)] = s.points
            w[i, : len(s.weights)] = s.weights
        return {"ids": np.array(self.ids, dtype=np.int64), "points": pts, "weights": w,
                "mass": np.array([x.mass for x in self.sigs], dtype=float),
                "retired_at": np.array(self.retired_at, dtype=float)}

    def load_state(self, d: dict[str, np.ndarray]) -> None:
        ids = np.asarray(d["ids"], dtype=np.int64)
        pts, w = np.asarray(d["points"], dtype=float), np.asarray(d["weights"], dtype=float)
        mass = np.asarray(d.get("mass", np.zeros(len(ids))), dtype=float)
        at = np.asarray(d.get("retired_at", np.zeros(len(ids))), dtype=float)
        if (pts.ndim != 3 or w.shape != pts.shape[:2]
                or not len(ids) == len(w) == len(mass) == len(at)):
            raise ValueError("memory: ids, points, weights, mass and retired_at do not agree "
                             "in shape")
        self.ids = [int(i) for i in ids]
        self.sigs = [Signature(p[wi > 0], wi[wi > 0], float(m))
                     for p, wi, m in zip(pts, w, mass, strict=True)]
        self.retired_at = [int(t) for t in at]
