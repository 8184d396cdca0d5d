"""The feature scale of the prototypes: a decayed robust mean and spread per dimension.

A sample's distance to a prototype adds up its dimensions in units of each dimension's
spread, so the spread decides what every channel costs. A plain mean and standard
deviation serve well-behaved channels (the wall's motor position and range, joint
angles) and fail two kinds a robot has:

* **heavy tails** — a range that drops out to its cap now and then, a sensor that spikes.
  A few far samples inflate the standard deviation, the bulk where the contexts differ is
  squashed into a sliver, and every spike is many spreads from every prototype, so the
  novelty rule hands it a prototype of its own;
* **rare flags** — a contact bit that is 1 in a share p of the samples has a standard
  deviation of sqrt(p (1 - p)), so a flip costs 1/sqrt(p) spreads: 10 at 1 %, and without
  bound as the flag goes quiet for a window (the spread decays towards zero).

Both are one fault: a single channel can put a sample arbitrarily far away. The rule here
bounds it. Every sample is *winsorized* per dimension to ``mean ± clip * spread`` (the
scale of the last block boundary) before anything else sees it — the nearest-prototype
test, the prototype updates, the novelty test and the statistics:

* the **mean** is the decayed mean of the winsorized samples. Spikes are sparse; a level
  that really moves (a wall that appears farther away, a flag held on) fills the blocks
  it comes in: a dimension with more than ``BURST`` = 10 % of a block clipped counts that
  block's samples as they came, so the window follows a new level within a few blocks
  instead of clipping it (a 4 % share of i.i.d. spikes puts more than 10 of 100 samples of
  a block out once in 500 blocks). A new region that fills less of a block (a farther
  wall seen only at the wide angles) is clipped until the window has widened, a few
  thousand samples;
* the **spread** is the decayed standard deviation of the samples that were *not* clipped
  (a clipped sample says only "far", not how far, so it does not widen the spread: with
  winsorized squares a share p of far samples would inflate the spread by
  1 / sqrt(1 - p clip^2), twofold at 3 %, and break down at 1 / clip^2);
* the spread is floored at ``1 / shrink`` of the plain standard deviation of the same
  window. Without it a rare flag's spread would be zero (its 0s are all alike and its 1s
  are clipped); with it the flag's spread stays positive and its 1s still land at
  ``clip`` spreads.

So a channel whose samples all lie within ``clip`` spreads (any bounded channel: a uniform
one reaches 1.73, a two-valued one 1/sqrt(p (1 - p)) <= clip while p >= 1 / (1 + clip^2),
a Gaussian one at 5 spreads once in 3.5 million) is never touched: its scale and every
state keep the bits of the plain moments. A spike costs at most ``clip`` spreads and moves
a prototype by a bounded step; a share of spikes below 1 / clip^2 (4 %) does not change
the spread (beyond that, at the warm-up, the far values are a mode of the channel, as the
plain moments see them). A rare flag's flip costs about ``clip`` spreads however rare the
flag is, as much as the full width of a continuous channel: flagged and unflagged samples
never share a prototype, and the flag does not outweigh every other channel together.

What no per-dimension rule can know is which channel matters: a channel of pure noise
with heavy tails was all but ignored by the plain moments (its spikes set its spread) and
now weighs with its bulk, like every other channel.

The warm-up, where the first scale is fitted, iterates the same winsorizing to its fixed
point, so spikes in the warm-up do not set the first scale either. The statistics change
only at block boundaries, so a sample's state never depends on the batching.
"""

from __future__ import annotations

import numpy as np

from .jit import COMPILED, njit
from .np_sums import pairwise_sum

__all__ = ["FeatureScale", "CLIP", "SHRINK", "BURST"]

CLIP = 5.0  # spreads from the mean at which a sample is winsorized
SHRINK = 32.0  # the spread is at least the plain standard deviation / SHRINK
BURST = 0.1  # a larger share of one block clipped in a dimension: its level moved


class FeatureScale:
    """Decayed robust moments per dimension: ``mean``, ``scale`` and the limits ``lo``,
    ``hi`` a sample is winsorized to (all set at block boundaries only)."""

    def __init__(self, decay: float = 1.0, clip: float = CLIP, shrink: float = SHRINK) -> None:
        self.decay = float(decay)  # per block
        self.clip = float(clip)  # <= 0: no winsorizing (the plain moments)
        self.shrink = float(shrink)  # <= 0: no floor
        self.n = 0.0
        self.z = np.zeros((2, 0))  # sums and squares of the winsorized samples
        self.kept = np.zeros((3, 0))  # count, sums and squares of the unclipped ones
        self.raw = np.zeros((2, 0))  # sums and squares of the samples as they came
        self.mean = self.scale = self.lo = self.hi = np.zeros(0)

    def winsorize(self, x: np.ndarray) -> np.ndarray:
        """x with each dimension clipped to [lo, hi]; x itself when nothing is outside, so
        a well-behaved channel keeps its bits (and no copy is made)."""
        if self.clip <= 0:
            return x
        if COMPILED and x.ndim == 2 and x.shape[1] == len(self.lo):
            if not _outside(x, self.lo, self.hi):  # one pass instead of four
                return x
        elif not ((x < self.lo) | (x > self.hi)).any():
            return x
        return np.clip(x, self.lo, self.hi)

    @staticmethod
    def _moments(x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """This block's sums: winsorized (2, d), kept (3, d: count, sums, squares), raw
        (2, d). A dimension with more than ``BURST`` of the block clipped is not spiking,
        its level moved (a farther wall, a contact held): its samples count as they came,
        so the window follows within a few blocks instead of clipping the new level."""
        if z is not x:
            k = z == x  # not clipped (a sample exactly at a limit counts as kept)
            moved = k.mean(0) < 1.0 - BURST
            if moved.any():
                k[:, moved] = True
                z = np.where(moved, x, z)
        zs, zq = z.sum(0), (z * z).sum(0)
        if z is x:  # nothing clipped: one set of sums serves all three
            return np.stack([zs, zq]), np.stack([np.full(x.shape[1], float(len(x))), zs, zq]), \
                np.stack([zs, zq])
        xk = np.where(k, x, 0.0)
        kept = np.stack([k.sum(0).astype(float), xk.sum(0), (xk * xk).sum(0)])
        return np.stack([zs, zq]), kept, np.stack([x.sum(0), (x * x).sum(0)])

    def fit(self, x: np.ndarray, passes: int = 50) -> np.ndarray:
        """First scale from the warm-up samples: winsorize at the scale they give until
        nothing changes. Returns the winsorized samples."""
        self._set(float(len(x)), *self._moments(x, x))
        z = x
        for _ in range(passes if self.clip > 0 else 0):
            w = self.winsorize(x)
            if w is z or np.array_equal(w, z):
                break
            z = w
            self._set(float(len(x)), *self._moments(x, z))
        return self.winsorize(x)

    def update(self, x: np.ndarray, z: np.ndarray) -> None:
        """Add one block: raw samples ``x`` and the same winsorized, ``z`` (``z is x``
        when nothing was clipped). The statistics decay by ``decay`` first."""
        g = self.decay
        if self.clip <= 0:  # the plain moments: one set of sums stands for all three
            if COMPILED and x.flags.c_contiguous and len(x):  # one pass, the same bits
                self.n, self.z, self.mean, self.scale = _plain_block(x, float(self.n), self.z,
                                                                     g)
                self.kept = self.raw = None
                self.lo = self.hi = self.mean
                return
            self._plain(g * self.n + len(x), g * self.z + np.stack([x.sum(0), (x * x).sum(0)]))
            return
        if z is x and COMPILED and x.flags.c_contiguous and len(x):  # the usual block
            (self.n, self.z, self.kept, self.raw, self.mean, self.scale, self.lo,
             self.hi) = _clean_block(x, float(self.n), self.z, self.kept, self.raw, g,
                                     self.clip, self.shrink)
            return
        zm, km, rm = self._moments(x, z)
        self._set(g * self.n + len(x), g * self.z + zm, g * self.kept + km, g * self.raw + rm)

    def _plain(self, n: float, z: np.ndarray) -> None:
        """What :meth:`_set` computes when nothing is ever clipped (kept = raw = all), in
        the per-block path without the three sets of sums (the same bits)."""
        self.n, self.z = n, z
        self.kept = self.raw = None  # derived from z when a snapshot asks (see state)
        self.mean = z[0] / n
        self.scale = np.sqrt(np.maximum(z[1] / n - self.mean * self.mean, 1e-12))
        self.lo = self.hi = self.mean  # unused: winsorize returns x when clip <= 0

    def _set(self, n: float, z: np.ndarray, kept: np.ndarray, raw: np.ndarray) -> None:
        self.n, self.z, self.kept, self.raw = n, z, kept, raw
        self.mean = z[0] / n
        cnt = np.maximum(kept[0], 1e-300)
        mk = kept[1] / cnt
        scale = np.sqrt(np.maximum(kept[2] / cnt - mk * mk, 1e-12))
        if self.shrink > 0:  # binds only where samples were clipped
            rmean = raw[0] / n
            floor = np.sqrt(np.maximum(raw[1] / n - rmean * rmean, 0.0)) / self.shrink
            scale = np.maximum(scale, floor)
        self.scale = scale
        self.lo = self.mean - self.clip * scale
        self.hi = self.mean + self.clip * scale

    def state(self) -> dict[str, np.ndarray]:
        """``stat``: count, sums and squares of the winsorized samples (the plain moments'
        format); ``stat_kept``: count, sums, squares of the unclipped ones, per dimension;
        ``stat_raw``: the count, sums and squares of the raw samples."""
        kept = (self.kept if self.kept is not None
                else np.vstack([np.full(self.z.shape[1], self.n), self.z]))
        raw = self.raw if self.raw is not None else self.z
        return {"stat": np.concatenate([[self.n], *self.z]),
                "stat_kept": kept.ravel().copy(),
                "stat_raw": np.concatenate([[self.n], *raw])}

    def load(self, d: dict[str, np.ndarray]) -> None:
        """From :meth:`state`; a snapshot from before the robust scale holds ``stat``
        alone, which then stands for all three (nothing was clipped)."""
        stat = np.asarray(d["stat"], dtype=float)
        dim = (len(stat) - 1) // 2
        z = stat[1:].reshape(2, dim).copy()
        raw = np.asarray(d["stat_raw"], dtype=float)[1:].reshape(2, dim).copy() \
            if "stat_raw" in d else z.copy()
        kept = np.asarray(d["stat_kept"], dtype=float).reshape(3, dim).copy() \
            if "stat_kept" in d else np.vstack([np.full(dim, stat[0]), z])
        self._set(float(stat[0]), z, kept, raw)


@njit(cache=True, nogil=True)
def _outside(x, lo, hi):  # pragma: no cover - compiled
    # ((x < lo) | (x > hi)).any()
    for i in range(x.shape[0]):
        for j in range(x.shape[1]):
            if x[i, j] < lo[j] or x[i, j] > hi[j]:
                return True
    return False


@njit(cache=True, nogil=True, inline="always")
def _max(a, b):  # pragma: no cover - compiled
    # np.maximum of two floats (a NaN in either is the result)
    return a if (a >= b or a != a) else b


@njit(cache=True, nogil=True)
def _column_sums(x):  # pragma: no cover - compiled
    # x.sum(0) and (x * x).sum(0) in numpy's orders: pairwise down a lone (contiguous)
    # column, row by row from 0.0 otherwise
    rows, d = x.shape
    s, q = np.zeros(d), np.zeros(d)
    if d == 1:
        col = np.ascontiguousarray(x[:, 0])
        s[0] = pairwise_sum(col, 0, rows)
        q[0] = pairwise_sum(col * col, 0, rows)
        return s, q
    for i in range(rows):
        for j in range(d):
            v = x[i, j]
            s[j] += v
            q[j] += v * v
    return s, q


@njit(cache=True, nogil=True)
def _plain_block(x, n, z, g):  # pragma: no cover - compiled
    # FeatureScale.update of the plain moments (clip <= 0) and _plain, in one pass
    rows, d = x.shape
    s, q = _column_sums(x)
    n_new = g * n + rows
    z2, mean, scale = np.empty((2, d)), np.empty(d), np.empty(d)
    for j in range(d):
        z2[0, j], z2[1, j] = g * z[0, j] + s[j], g * z[1, j] + q[j]
        mean[j] = z2[0, j] / n_new
        scale[j] = np.sqrt(_max(z2[1, j] / n_new - mean[j] * mean[j], 1e-12))
    return n_new, z2, mean, scale


@njit(cache=True, nogil=True)
def _clean_block(x, n, z, kept, raw, g, clip, shrink):  # pragma: no cover - compiled
    # FeatureScale.update of a block nothing was clipped in (``z is x``: _moments' one
    # set of sums for all three), then _set, in one pass: numpy's column sums (pairwise
    # down a lone contiguous column, row by row from 0.0 otherwise) and its elementwise
    # operations in the same order, so the same bits. Returns the fields _set writes.
    rows, d = x.shape
    s, q = _column_sums(x)
    n_new = g * n + rows
    z2, kept2, raw2 = np.empty((2, d)), np.empty((3, d)), np.empty((2, d))
    mean, scale = np.empty(d), np.empty(d)
    lo, hi = np.empty(d), np.empty(d)
    for j in range(d):
        z2[0, j], z2[1, j] = g * z[0, j] + s[j], g * z[1, j] + q[j]
        kept2[0, j] = g * kept[0, j] + float(rows)
        kept2[1, j], kept2[2, j] = g * kept[1, j] + s[j], g * kept[2, j] + q[j]
        raw2[0, j], raw2[1, j] = g * raw[0, j] + s[j], g * raw[1, j] + q[j]
        mean[j] = z2[0, j] / n_new
        cnt = _max(kept2[0, j], 1e-300)
        mk = kept2[1, j] / cnt
        sc = np.sqrt(_max(kept2[2, j] / cnt - mk * mk, 1e-12))
        if shrink > 0:
            rmean = raw2[0, j] / n_new
            sc = _max(sc, np.sqrt(_max(raw2[1, j] / n_new - rmean * rmean, 0.0)) / shrink)
        scale[j] = sc
        lo[j] = mean[j] - clip * sc
        hi[j] = mean[j] + clip * sc
    return n_new, z2, kept2, raw2, mean, scale, lo, hi
