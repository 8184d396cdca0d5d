"""Incremental discretization of sensorimotor samples into prototype states.

A short warm-up collects samples for the feature scale and a k-means++ seeding; after
that each prototype moves towards the samples it wins (mini-batch k-means with a
capped count, so prototypes keep tracking slow drift). The vocabulary follows the world:
a sample far from every prototype (``novelty`` times the typical distance: the warm-up's,
or with ``follow`` the vocabulary's own spacing when regions trade prototypes) is a
region never seen before, and the least-used prototype (decayed win counts) moves there
(with ``settle`` > 0 the longest unvisited instead, and one just moved stays for
``settle`` blocks), so a wall that appears later gets states of its own instead of
borrowing its neighbours'. With ``moved_usage="median"`` a moved prototype starts at the
vocabulary's median usage, so it is not the next one moved (:meth:`Prototypes._start_usage`).
The feature scale is a decayed mean and spread of winsorized samples
(:mod:`hsmc.core.scaling`), so it follows recent data rather than all of history, and a
spike or a rare flag costs a bounded number of spreads. Updates are applied only at fixed
global sample indices (every ``block`` samples), so a sample's state never depends on how
the caller batched the stream.
"""

from __future__ import annotations

import warnings

import numpy as np

from .jit import COMPILED, njit
from .kernels import block_update
from .np_sums import row_sum
from .scaling import CLIP, FeatureScale
from .seeding import kmeans

__all__ = ["Prototypes", "nearest"]

IDLE_BLOCKS = 20  # blocks without a win: a prototype of a region the world left
CHURN_BLOCKS = 50  # a prototype moved again this soon: regions trade prototypes
STRETCH = 1.3  # x the warm-up's typical distance: a vocabulary spread over more regions
CHUNK = 2048  # samples per product when many are classified at once (a window re-read)


def nearest(x: np.ndarray, centers: np.ndarray, sq: np.ndarray | None = None) -> np.ndarray:
    """Index of the nearest center for each row of x (squared Euclidean; |x|^2 is the
    same for every center, so only |c|^2 - 2 x.c is compared). ``sq``: cached |c|^2.

    The product is taken with the doubled centers and the difference formed in place: one
    pass and one (n, P) temporary fewer than ``sq - 2.0 * (x @ centers.T)``, and the same
    bits, because doubling is exact in floating point (every product and partial sum of
    the matrix product is exactly twice the undoubled one)."""
    sq = (centers * centers).sum(1) if sq is None else sq
    if len(x) > CHUNK:
        return _nearest_chunked(x, centers, sq)
    d = x @ (centers + centers).T
    if COMPILED and d.flags.c_contiguous:
        return _argmin_after(sq, d)  # the subtraction and argmin in one pass
    np.subtract(sq, d, out=d)
    return np.argmin(d, axis=1)


@njit(cache=True, nogil=True)
def _argmin_after(sq, d):  # pragma: no cover - compiled
    # np.argmin(sq - d, axis=1), a row at a time through one buffer (numba's argmin
    # keeps numpy's rule: the first smallest, a NaN first)
    n, p = d.shape
    out, row = np.empty(n, np.int64), np.empty(p)
    for i in range(n):
        for j in range(p):
            row[j] = sq[j] - d[i, j]
        out[i] = np.argmin(row)
    return out


def _nearest_chunked(x: np.ndarray, centers: np.ndarray, sq: np.ndarray) -> np.ndarray:
    """:func:`nearest` of many samples (a window re-read after prototypes moved: 30 000
    of them) in fixed chunks of ``CHUNK`` rows through one buffer that stays in cache: the
    same products row by row, 2.5 x faster than one (n, P) temporary of 36 MB, which is
    written, read and freed at memory speed."""
    twice = (centers + centers).T
    out = np.empty(len(x), dtype=np.int64)
    buf = np.empty((CHUNK, len(centers)))
    for a in range(0, len(x), CHUNK):
        b = min(a + CHUNK, len(x))
        d = np.matmul(x[a:b], twice, out=buf[: b - a])
        np.subtract(sq, d, out=d)
        out[a:b] = np.argmin(d, axis=1)
    return out


@njit(cache=True, nogil=True)
def _standardized(x, mean, scale):  # pragma: no cover - compiled
    # (x - mean) / scale
    n, d = x.shape
    z = np.empty((n, d))
    for i in range(n):
        for j in range(d):
            z[i, j] = (x[i, j] - mean[j]) / scale[j]
    return z


@njit(cache=True, nogil=True)
def _rescaled(centers, mean, scale):  # pragma: no cover - compiled
    # (centers - mean) / scale and its rows' squared norms, numpy's bits (the norms
    # summed as numpy sums a row, :func:`hsmc.core.np_sums.row_sum`)
    p, d = centers.shape
    z, sq = np.empty((p, d)), np.empty(p)
    sqr = np.empty((p, d))
    for i in range(p):
        for j in range(d):
            z[i, j] = (centers[i, j] - mean[j]) / scale[j]
            sqr[i, j] = z[i, j] * z[i, j]
        sq[i] = row_sum(sqr, i, d)
    return z, sq


class Prototypes:
    """Prototype states in raw coordinates, with a running feature scale."""

    def __init__(self, n: int, *, count_cap: float = 2000.0, seed: int = 0,
                 novelty: float = 6.0, decay: float = 0.99, max_new: int = 4,
                 scale_decay: float = 1.0, clip: float = CLIP,
                 settle: int = 0, follow: float = 0.0, moved_usage: str = "one") -> None:
        self.n = int(n)
        self.count_cap = float(count_cap)
        self.seed = int(seed)
        self.novelty = float(novelty)  # x typical distance; 0 disables new prototypes
        self.decay = float(decay)  # per block, of the usage counts
        self.max_new = int(max_new)  # prototypes moved per block at most
        self.scale_decay = float(scale_decay)  # per block, of the scale statistics
        self.usage = np.zeros(self.n)
        self.settle = int(settle)  # blocks a moved prototype is not moved again (0: off)
        self.moved_usage = moved_usage  # "median" or "one": a moved prototype's usage
        self.unseen = np.zeros(self.n)  # blocks since each prototype last won a sample
        self.since = np.full(self.n, 1e9)  # blocks since it last moved (never: 1e9)
        self._churn = 0  # moves in this block of prototypes moved in the last CHURN_BLOCKS
        self.typical = 0.0  # median sample-to-prototype distance at warm-up (scaled)
        self.follow = float(follow)  # per block: how fast ``reach`` follows the median
        self.reach = 0.0  # the vocabulary's own spacing (:meth:`_follow`), >= typical used
        self.moved = 0  # prototypes moved to novel regions so far
        self.centers: np.ndarray | None = None  # (n, d) raw coordinates
        self.counts = np.zeros(self.n)
        self.stats = FeatureScale(self.scale_decay, clip)  # winsorizes every sample first
        self.mean: np.ndarray | None = None
        self.scale: np.ndarray | None = None
        self._scaled: np.ndarray | None = None
        self._sq: np.ndarray | None = None

    @property
    def ready(self) -> bool:
        return self.centers is not None

    def fit_warmup(self, x: np.ndarray) -> None:
        """Seed the scale and the prototypes from the warm-up samples."""
        x = self.stats.fit(x)
        self._refresh_scale()
        z = (x - self.mean) / self.scale
        k = min(self.n, len(np.unique(z, axis=0)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cent, lab = kmeans(z, k, seed=self.seed, n_iter=20)
        if k < self.n:  # too few distinct samples: duplicate, they split later
            cent = np.vstack([cent, cent[np.arange(self.n - k) % k]])
        self.centers = cent * self.scale + self.mean
        self.counts = np.bincount(lab, minlength=self.n).astype(float)[: self.n] + 1.0
        self.usage = self.counts.copy()
        self._scaled = cent
        self._sq = (cent * cent).sum(1)
        self.typical = float(np.median(np.sqrt(((z - cent[lab]) ** 2).sum(1)))) or 1e-6
        self.reach = self.typical

    def limit(self) -> float:
        """Distance beyond which a sample is novel: ``novelty`` typical distances, the
        typical distance being the warm-up's or, with ``follow``, the vocabulary's own
        spacing when that has grown: a vocabulary stretched over more walls than it was
        placed on covers each more coarsely, and its own spacing is not a novel region."""
        return self.novelty * max(self.typical, self.reach)

    def _refresh_scale(self) -> None:
        self.mean, self.scale = self.stats.mean, self.stats.scale
        if self.centers is None:
            return
        if COMPILED and self.centers.flags.c_contiguous:  # every block: one pass
            self._scaled, self._sq = _rescaled(self.centers, self.mean, self.scale)
        else:
            self._scaled = (self.centers - self.mean) / self.scale
            self._sq = (self._scaled * self._scaled).sum(1)

    def classify(self, x: np.ndarray) -> np.ndarray:
        """Nearest prototype of each raw sample, with the current scale."""
        x = self.stats.winsorize(x)
        if COMPILED and x.ndim == 2 and x.flags.c_contiguous:
            z = _standardized(x, self.mean, self.scale)  # one pass, the same bits
        else:
            z = (x - self.mean) / self.scale
        return nearest(z, self._scaled, self._sq)

    def neighbours(self, m: int) -> np.ndarray:
        """(n, m) the m nearest other prototypes of each, in scaled coordinates (ties by
        index): whose transition rows a prototype's row can borrow from."""
        m = min(int(m), self.n - 1)
        z = self._scaled
        d = self._sq[:, None] + self._sq[None, :] - 2.0 * (z @ z.T)
        np.fill_diagonal(d, np.inf)
        return np.argsort(d, axis=1, kind="stable")[:, :m].astype(np.int64)

    def update(self, x: np.ndarray, states: np.ndarray) -> dict[int, int]:
        """Apply one block of mini-batch k-means updates, move prototypes to novel
        regions, and refresh the scale. Returns {moved prototype: the prototype nearest
        its old place}, so past occurrences of a moved state can be given to the state
        that now covers that place. The samples are winsorized at the block's scale, as
        :meth:`classify` saw them."""
        raw, x = x, self.stats.winsorize(x)
        self.counts, self.usage = self.counts.copy(), self.usage.copy()  # new arrays
        before = self._scaled.copy() if self.follow > 0 else None  # the block's prototypes
        limit = self.limit()
        m, calm = block_update(np.ascontiguousarray(x, dtype=float), states, self.centers,
                               self.counts, self.usage, self.count_cap, self.decay, self.mean,
                               self.scale, self._scaled, limit * limit if self.novelty > 0
                               else 0.0)
        self._churn = 0
        moved = {} if calm else self._grow(x, states, m > 0)
        if before is not None and len(x):
            self._follow(x, states, before)
        self.unseen = np.where(m > 0, 0.0, self.unseen + 1.0)
        self.since = self.since + 1.0
        self.stats.update(raw, x)
        self._refresh_scale()
        return moved

    def _follow(self, x: np.ndarray, states: np.ndarray, before: np.ndarray) -> None:
        """The vocabulary's own spacing, for the novelty distance. While novel samples
        take prototypes that were themselves moved lately (the world needs more than
        there are, and regions trade them) and the covered samples lie well beyond the
        warm-up's spacing (``STRETCH``; a little beyond is only the k-means not having
        seen them), it follows their median distance, so the regions share the
        prototypes more coarsely instead of trading them. Once prototypes lie idle (a
        region the world left, whose prototypes a returning region may take) it goes
        back to the warm-up's."""
        if not self._churn and self.reach == self.typical:
            return  # the usual block: nothing to follow, nothing to go back to
        if self._idle():
            target = self.typical
        elif self._churn:  # (rare: the distances are taken only then)
            d = np.sqrt((((x - self.mean) / self.scale - before[states]) ** 2).sum(1))
            covered = d[d <= self.limit()]  # how coarsely the vocabulary covers the block
            if not len(covered) or np.median(covered) <= STRETCH * self.typical:
                return
            target = float(np.median(covered))
        else:
            return
        self.reach += self.follow * (target - self.reach)

    def _grow(self, x: np.ndarray, states: np.ndarray, won: np.ndarray) -> dict[int, int]:
        """Move spare prototypes onto the block's novel samples, farthest first; each
        moved prototype covers the samples near it. Spare: not won in this block, the
        least used first. With ``settle`` > 0, also not moved in the last ``settle``
        blocks, and the longest unvisited first (a region the world left): by default a
        prototype just moved, least used of all, is the next one moved whenever its new
        region goes unvisited for a block, and when the world needs more prototypes at
        the novelty spacing than there are (five walls do), regions trade prototypes and
        none keeps its states (README, "Vocabulary options")."""
        z = (x - self.mean) / self.scale
        dist = np.sqrt(np.maximum(((z - self._scaled[states]) ** 2).sum(1), 0.0))
        limit = self.limit()
        novel = dist > limit
        if not novel.any():
            return {}
        spare = np.flatnonzero(~won & (self.since >= self.settle))
        if self.settle:
            spare = spare[np.lexsort((self.usage[spare], -self.unseen[spare]))]
        else:  # the first version's order
            spare = spare[np.argsort(self.usage[spare], kind="stable")]
        spare = spare[: self.max_new]
        moved: list[int] = []
        old = self.centers.copy()
        far = dist.copy()
        start = self._start_usage()
        for j in spare:
            i = int(np.argmax(np.where(novel, far, -1.0)))
            if not novel[i]:
                break
            self._churn += int(self.since[j] < CHURN_BLOCKS)
            self.centers[j] = x[i]
            self.counts[j] = 1.0
            self.usage[j] = start
            self.unseen[j] = self.since[j] = 0.0
            moved.append(int(j))
            far = np.minimum(far, np.sqrt(((z - z[i]) ** 2).sum(1)))
            novel &= far > limit
        self.moved += len(moved)
        if not moved:
            return {}
        stay = np.setdiff1d(np.arange(self.n), moved)
        oz = (old[moved] - self.mean) / self.scale
        sz = (self.centers[stay] - self.mean) / self.scale
        near = stay[nearest(oz, sz)]
        return {int(j): int(r) for j, r in zip(moved, near, strict=True)}

    def _start_usage(self) -> float:
        """The usage a prototype moved to a novel region starts with. At one (the first
        version's rule) it is the least used of all, so it is the next one moved whenever
        its new region goes a block unvisited: the new regions trade a few prototypes
        among themselves while the old ones keep their fine spacing (translate5-appear
        seed 0, end of the run: walls 0-2 held 38-41 prototypes of their own each, walls 3
        and 4 9 and 12, and 12 more shared by both; 11 % of the samples in shared states,
        and most level-1 errors there). With ``moved_usage="median"`` it starts at the
        vocabulary's median and competes as an equal (32 33 28 24 32, 0.4 % shared),
        except while prototypes lie idle (a region the world left and may come back to):
        then the first version's rule keeps those for as long as their decayed usage
        stays above a newcomer's, instead of handing them out at once (translate5-return,
        ARI of the returned walls from + 3 000: 0.922-0.996 handed out, 0.982-0.992
        kept)."""
        if self.moved_usage == "median" and not self._idle():
            return float(np.median(self.usage))
        return 1.0

    def _idle(self) -> bool:
        """Prototypes lie idle (``max_new`` have won nothing for ``IDLE_BLOCKS``): a region
        the world left, whose prototypes a returning region may want back."""
        return int((self.unseen >= IDLE_BLOCKS).sum()) >= self.max_new

    def state_dict(self) -> dict[str, np.ndarray]:
        return {
            "centers": self.centers,
            "counts": self.counts,
            "usage": self.usage,
            **self.stats.state(),  # stat, stat_kept, stat_raw
            "growth": np.array([self.typical, self.moved], dtype=float),
            "reach": np.array([self.reach], dtype=float),
            "unseen": self.unseen,
            "since": self.since,
        }

    def load_state(self, d: dict[str, np.ndarray]) -> None:
        self.centers = np.array(d["centers"], dtype=float)
        self.counts = np.array(d["counts"], dtype=float)
        self.usage = np.array(d["usage"], dtype=float)
        self.typical, moved = (float(v) for v in np.asarray(d["growth"], dtype=float))
        self.moved = int(moved)
        self.reach = float(np.asarray(d.get("reach", [self.typical]), dtype=float)[0])
        # absent in snapshots from before the settling: nothing recently moved or unvisited
        self.unseen = np.array(d.get("unseen", np.zeros(self.n)), dtype=float)
        self.since = np.array(d.get("since", np.full(self.n, 1e9)), dtype=float)
        self.stats.load(d)
        self._refresh_scale()
