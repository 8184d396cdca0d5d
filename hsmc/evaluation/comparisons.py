"""The comparison columns of ``hsmc eval``, computed from the world's own samples and
truth, never from the learner: the label-trained ceiling (what a causal learner could
reach), the paper's batch method and a Gaussian HMM (what the usual tools give, k given).
"""

from __future__ import annotations

import numpy as np

from ..core.config import LearnerConfig
from .baseline import paper_labels, paper_states
from .ceiling import ceiling_ari
from .hmm import hmm_ari
from .metrics import adjusted_rand

__all__ = ["comparison_columns", "HMM_STATES_FACTOR"]

HMM_STATES_FACTOR = 3  # hmm_ari_3k: an HMM with 3 x the true number of states


def comparison_columns(x: np.ndarray, truth: np.ndarray, k: int, *, seed: int,
                       config: LearnerConfig, ceiling: bool = True, paper: bool = False,
                       hmm: bool = False) -> dict:
    """Columns over the second half of one pass ``x`` (n, motor+sensor) against ``truth``
    (n,) with the true number of contexts ``k``: ``ceiling_ari_top``, ``paper_ari_state``
    and ``paper_ari_transition``, ``hmm_ari`` and ``hmm_ari_3k`` (None when not run), and
    ``hmm_covariance`` (the HMMs' covariance types, k then 3k: "full" unless singular)."""
    half = len(x) // 2
    h = slice(half, None)
    out: dict = {"ceiling_ari_top": None, "paper_ari_state": None,
                 "paper_ari_transition": None, "hmm_ari": None, "hmm_ari_3k": None,
                 "hmm_covariance": None}
    if ceiling and half >= config.n_prototypes and len(np.unique(truth[:half])) > 1:
        out["ceiling_ari_top"] = ceiling_ari(x, truth, half, seed=seed,
                                             n_prototypes=config.n_prototypes, config=config)
    if paper:
        s = paper_states(x, config.n_prototypes, seed=seed)
        out["paper_ari_state"] = adjusted_rand(truth[h], paper_labels(s, k)[h])
        out["paper_ari_transition"] = adjusted_rand(
            truth[h], paper_labels(s, k, level="transition")[h])
    if hmm:
        out["hmm_ari"], cov = hmm_ari(x, truth, half, k, seed=seed)
        out["hmm_ari_3k"], cov_3k = hmm_ari(x, truth, half, HMM_STATES_FACTOR * k, seed=seed)
        out["hmm_covariance"] = [cov, cov_3k]
    return out
