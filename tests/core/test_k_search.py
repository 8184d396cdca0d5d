"""The k search's climb looks one further on a tie: when k + 1 is no worse than the best k
by a paired standard error, k + 2 is scored too. A world with new walls among the known
ones (``40000:1,3;40000:0-4`` seed 3) had k = 4 within noise of k = 3 (-3.4275 against
-3.4266 nats a transition) and k = 5 ahead (-3.4254); the climb stopped at 3 and the
steady re-fits kept three contexts for five walls to the end (ARI from + 10 000 0.618;
0.998 with the look further)."""

import numpy as np

from hsmc.core.recluster import _search_k


def _scores(means: dict[int, float], sd: float = 0.05, n: int = 4000):
    """Per-transition held-out scores sharing one noise (paired), plus a little their own."""
    common = np.random.default_rng(0).normal(0.0, 0.5, n)

    def score(k: int) -> np.ndarray:
        own = np.random.default_rng(k).normal(0.0, sd, n)
        return means.get(k, -3.7) + common + own - own.mean()

    return score


def test_a_tie_one_up_looks_one_further():
    means = {1: -3.56, 2: -3.43, 3: -3.4266, 4: -3.4275, 5: -3.4254, 6: -3.4301}
    k, tried = _search_k(_scores(means), 3, 16, False)
    assert k == 5 and 5 in tried


def test_a_clear_loss_one_up_stops_the_climb():
    means = {1: -3.56, 2: -3.43, 3: -3.4266, 4: -3.45, 5: -3.40, 6: -3.4301}
    k, tried = _search_k(_scores(means), 3, 16, False)
    assert k == 3 and 5 not in tried  # k + 2 is only looked at after a tie


def test_the_look_further_stays_within_k_max():
    means = {2: -3.43, 3: -3.4266, 4: -3.4270}
    k, tried = _search_k(_scores(means), 3, 4, False)
    assert k == 3 and max(tried) == 4
