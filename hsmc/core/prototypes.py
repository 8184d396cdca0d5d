"""Incremental discretization of sensorimotor samples into prototype states.

A short warm-up collects samples for the feature scale and a k-means++ seeding; after
that each prototype moves towards the samples it wins (mini-batch k-means with a
capped count, so prototypes keep tracking slow drift). Updates are applied only at fixed
global sample indices (every ``block`` samples), so a sample's state never depends on
how the caller batched the stream.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.cluster.vq import kmeans2

__all__ = ["Prototypes", "nearest"]


def nearest(x: np.ndarray, centers: np.ndarray, sq: np.ndarray | None = None) -> np.ndarray:
    """Index of the nearest center for each row of x (squared Euclidean; |x|^2 is the
    same for every center, so only |c|^2 - 2 x.c is compared). ``sq``: cached |c|^2."""
    sq = (centers * centers).sum(1) if sq is None else sq
    return np.argmin(sq[None, :] - 2.0 * (x @ centers.T), axis=1)


class Prototypes:
    """Prototype states in raw coordinates, with a running feature scale."""

    def __init__(self, n: int, *, count_cap: float = 2000.0, seed: int = 0) -> None:
        self.n = int(n)
        self.count_cap = float(count_cap)
        self.seed = int(seed)
        self.centers: np.ndarray | None = None  # (n, d) raw coordinates
        self.counts = np.zeros(self.n)
        self.mean: np.ndarray | None = None
        self.scale: np.ndarray | None = None
        self._stat_n = 0.0
        self._stat_sum: np.ndarray | None = None
        self._stat_sq: np.ndarray | None = None
        self._scaled: np.ndarray | None = None
        self._sq: np.ndarray | None = None

    @property
    def ready(self) -> bool:
        return self.centers is not None

    def fit_warmup(self, x: np.ndarray) -> None:
        """Seed the scale and the prototypes from the warm-up samples."""
        self._stat_n = float(len(x))
        self._stat_sum = x.sum(0)
        self._stat_sq = (x * x).sum(0)
        self._refresh_scale()
        z = (x - self.mean) / self.scale
        k = min(self.n, len(np.unique(z, axis=0)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cent, lab = kmeans2(z, k, minit="++", seed=self.seed, iter=20)
        if k < self.n:  # too few distinct samples: duplicate, they split later
            cent = np.vstack([cent, cent[np.arange(self.n - k) % k]])
        self.centers = cent * self.scale + self.mean
        self.counts = np.bincount(lab, minlength=self.n).astype(float)[: self.n] + 1.0
        self._scaled = cent
        self._sq = (cent * cent).sum(1)

    def _refresh_scale(self) -> None:
        mean = self._stat_sum / self._stat_n
        var = self._stat_sq / self._stat_n - mean * mean
        self.mean = mean
        self.scale = np.sqrt(np.maximum(var, 1e-12))
        if self.centers is not None:
            self._scaled = (self.centers - self.mean) / self.scale
            self._sq = (self._scaled * self._scaled).sum(1)

    def classify(self, x: np.ndarray) -> np.ndarray:
        """Nearest prototype of each raw sample, with the current scale."""
        return nearest((x - self.mean) / self.scale, self._scaled, self._sq)

    def update(self, x: np.ndarray, states: np.ndarray) -> None:
        """Apply one block of mini-batch k-means updates and refresh the scale."""
        m = np.bincount(states, minlength=self.n).astype(float)
        sums = np.stack([np.bincount(states, x[:, j], minlength=self.n)
                         for j in range(x.shape[1])], axis=1)
        self.counts = np.minimum(self.counts + m, self.count_cap)
        won = m > 0
        step = (sums[won] - m[won, None] * self.centers[won]) / self.counts[won, None]
        self.centers[won] += step
        self._stat_n += len(x)
        self._stat_sum = self._stat_sum + x.sum(0)
        self._stat_sq = self._stat_sq + (x * x).sum(0)
        self._refresh_scale()

    def state_dict(self) -> dict[str, np.ndarray]:
        return {
            "centers": self.centers,
            "counts": self.counts,
            "stat": np.concatenate([[self._stat_n], self._stat_sum, self._stat_sq]),
        }

    def load_state(self, d: dict[str, np.ndarray]) -> None:
        self.centers = np.array(d["centers"], dtype=float)
        self.counts = np.array(d["counts"], dtype=float)
        stat = np.asarray(d["stat"], dtype=float)
        dim = (len(stat) - 1) // 2
        self._stat_n, self._stat_sum, self._stat_sq = stat[0], stat[1 : 1 + dim], stat[1 + dim :]
        self._refresh_scale()
