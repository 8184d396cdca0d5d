"""k-means with k-means++ seeds, the bits of ``scipy.cluster.vq.kmeans2(data, k,
minit="++", seed=seed)`` at a fraction of the cost.

scipy's seeding recomputes every sample's distance to all the seeds chosen so far before
each draw, O(k² n): for the discretizer's warm-up (150 prototypes over 1 000 samples) that
was 35-50 of its 50-70 ms, paid once per agent, all at once when a fleet's agents start
together. The nearest-seed distance only ever changes by the newest seed, so it is kept
as a running minimum, O(k n). The minimum of the same pairwise distances is the same
number (cdist computes each pair on its own), so the seeds, the random draws and the
k-means after them are unchanged (``tests/core/test_seeding.py`` checks it against
scipy). Owning the seeding also keeps the learner's bits when scipy's ``seed=``
argument moves to its new generators.
"""

from __future__ import annotations

import numpy as np
from scipy.cluster.vq import kmeans2
from scipy.spatial.distance import cdist

__all__ = ["kmeans_pp", "kmeans", "lloyd"]


def kmeans_pp(data: np.ndarray, k: int, seed: int) -> np.ndarray:
    """(k, d) seeds drawn by k-means++ from the rows of ``data`` (n, d) with
    ``numpy.random.RandomState(seed)``, as scipy's ``minit="++"`` draws them: the first
    uniformly, each next one with probability proportional to its squared distance to
    the nearest seed so far."""
    data = np.asarray(data, dtype=float)
    flat = data.ndim == 1
    pts = data[:, None] if flat else data
    rng = np.random.RandomState(seed)
    seeds = np.empty((int(k), pts.shape[1]))
    nearest_d2 = None
    for i in range(int(k)):
        if i == 0:
            idx = int(rng.randint(len(pts), dtype="int64"))
        else:
            new = cdist(seeds[i - 1 : i], pts, metric="sqeuclidean")[0]
            nearest_d2 = new if nearest_d2 is None else np.minimum(nearest_d2, new,
                                                                    out=nearest_d2)
            cumprobs = (nearest_d2 / nearest_d2.sum()).cumsum()
            idx = int(np.searchsorted(cumprobs, rng.uniform()))
        seeds[i] = pts[idx]
    return seeds[:, 0] if flat else seeds


def lloyd(data: np.ndarray, centroids: np.ndarray,
          n_iter: int) -> tuple[np.ndarray, np.ndarray]:
    """``kmeans2(data, centroids, minit="matrix", iter=n_iter)``, stopped once the labels
    repeat: the centroids of the same labels are the same bits (an empty cluster keeps
    its centroid either way), so every later iteration would return the same centroids
    and labels."""
    cent, lab = kmeans2(data, centroids, minit="matrix", iter=1)
    for _ in range(n_iter - 1):
        cent, nxt = kmeans2(data, cent, minit="matrix", iter=1)
        if np.array_equal(nxt, lab):
            break
        lab = nxt
    return cent, lab


def kmeans(data: np.ndarray, k: int, *, seed: int,
           n_iter: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Centroids and labels of ``n_iter`` Lloyd iterations from :func:`kmeans_pp` seeds:
    ``kmeans2(data, k, minit="++", seed=seed, iter=n_iter)``. Empty clusters keep their
    previous centroid and warn, as kmeans2 does."""
    return lloyd(data, kmeans_pp(data, k, seed), n_iter)
