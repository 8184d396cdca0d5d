"""The label-trained ceiling of a world: how well a causal learner *could* say which
context it is in, given the learner's own model class and the true contexts to fit it.

States are 150 k-means prototypes of the standardized joint motor+sensor vector, fitted on
the first half (no learner involved, so every world gets the same yardstick); the sticky
switching filter's per-context models are estimated from the TRUE labels of the first
half (:func:`~hsmc.evaluation.metrics.label_trained_filter`), and the filter's argmax is
scored by per-sample ARI on the second half. A learner that finds the contexts without
labels should get close to it, and no causal learner on the same states beats it by much.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..core.config import LearnerConfig
from ..core.prototypes import nearest
from ..core.seeding import kmeans
from .metrics import carried_ari, label_trained_filter

__all__ = ["joint_states", "ceiling_ari"]


def joint_states(x: np.ndarray, half: int, n_prototypes: int = 150,
                 seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(states (n,), centres (P, d) in standardized units): k-means of the first half's
    standardized samples, every sample assigned to its nearest centre."""
    if not 0 < half <= len(x) or half < n_prototypes:
        raise ValueError(f"need {n_prototypes} <= half <= {len(x)} samples, got half={half}")
    mean, std = x[:half].mean(0), np.maximum(x[:half].std(0), 1e-12)
    z = (x - mean) / std
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # empty clusters are re-seeded, not an error
        cent, _ = kmeans(z[:half], n_prototypes, seed=seed, n_iter=20)
    return nearest(z, cent), cent


def _neighbours(cent: np.ndarray, m: int) -> np.ndarray:
    """(P, m) the m nearest other centres of each (the learner's row back-off)."""
    sq = (cent * cent).sum(1)
    d = sq[:, None] + sq[None, :] - 2.0 * (cent @ cent.T)
    np.fill_diagonal(d, np.inf)
    return np.argsort(d, axis=1, kind="stable")[:, : min(m, len(cent) - 1)].astype(np.int64)


def ceiling_ari(x: np.ndarray, truth: np.ndarray, half: int, *, seed: int = 0,
                n_prototypes: int = 150, config: LearnerConfig | None = None) -> float:
    """Per-sample ARI over samples >= half of the label-trained filter's argmax context
    against ``truth``, on joint-vector prototypes (the learner's priors from ``config``)."""
    cfg = config or LearnerConfig()
    states, cent = joint_states(x, half, n_prototypes, seed)
    nbrs = _neighbours(cent, cfg.neighbours) if cfg.neighbours else None
    post, _, ends, _ = label_trained_filter(
        states, truth, n_prototypes, half, trans_prior=cfg.replace(motor="position").row_prior,
        entry_prior=cfg.entry_prior, neighbours=nbrs)
    return carried_ari(post, ends, np.asarray(truth), half)
