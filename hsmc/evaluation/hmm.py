"""The usual tool as a comparison column: ``hmmlearn.GaussianHMM``, batch, k given.

What a reader would try first: standardize the joint motor+sensor vectors (first-half
statistics), fit a Gaussian HMM with full covariances by EM on the first half, decode the
second half by Viterbi, and score the decoded states by per-sample ARI. A binary channel
(the arm's contact flag) can make a full covariance singular; the fit then falls back to
diagonal covariances, and the run says which one it used. The fit is capped
(``n_iter`` EM iterations on at most ``max_train`` contiguous samples, the end of the first
half) so a column costs seconds, not minutes. hmmlearn is an optional extra
(``pip install -e '.[baselines]'``), imported only when this baseline runs.
"""

from __future__ import annotations

import logging
import warnings
from typing import Any

import numpy as np

from .metrics import adjusted_rand

__all__ = ["hmm_ari", "require_hmmlearn"]


def require_hmmlearn() -> Any:
    """The ``hmmlearn.hmm`` module, or an ImportError that says how to install it."""
    try:
        from hmmlearn import hmm
    except ImportError:
        raise ImportError("--baseline hmm needs hmmlearn: pip install -e '.[baselines]' "
                          "(or pip install 'hsmc[baselines]')") from None
    return hmm


def hmm_ari(x: np.ndarray, truth: np.ndarray, half: int, k: int, *, seed: int = 0,
            n_iter: int = 30, max_train: int = 20000) -> tuple[float, str]:
    """(per-sample ARI over samples >= half of a k-state Gaussian HMM's Viterbi path, the
    covariance type used: "full", or "diag" when the full fit was singular)."""
    if k < 1 or not 0 < half < len(x):
        raise ValueError(f"need k >= 1 and 0 < half < {len(x)}, got k={k}, half={half}")
    hmm = require_hmmlearn()
    mean, std = x[:half].mean(0), np.maximum(x[:half].std(0), 1e-12)
    z = (x - mean) / std
    for covariance in ("full", "diag"):
        try:
            path = _viterbi(hmm, z, half, k, covariance, seed, n_iter, max_train)
            break
        except (ValueError, np.linalg.LinAlgError):
            if covariance == "diag":
                raise
    return adjusted_rand(truth[half:], path), covariance


def _viterbi(hmm: Any, z: np.ndarray, half: int, k: int, covariance: str, seed: int,
             n_iter: int, max_train: int) -> np.ndarray:
    model = hmm.GaussianHMM(n_components=k, covariance_type=covariance, n_iter=n_iter,
                            tol=1e-3, random_state=seed, min_covar=1e-3)
    chatter = logging.getLogger("hmmlearn.base")  # "not converging": the cap is deliberate
    level = chatter.level
    chatter.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model.fit(z[max(0, half - max_train): half])
            return model.predict(z[half:])
    finally:
        chatter.setLevel(level)
