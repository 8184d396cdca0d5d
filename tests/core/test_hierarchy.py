import numpy as np

from hsmc.core.hierarchy import agglomerate, context_flow, meta_levels


def _sequence(pairs_p: float, n: int = 20000, k: int = 6, seed: int = 0) -> np.ndarray:
    """Context sequence: with probability pairs_p the next context is the partner of the
    current one (0-1, 2-3, 4-5), otherwise uniform among the others."""
    rng = np.random.default_rng(seed)
    seq = [0]
    for _ in range(n):
        c = seq[-1]
        if rng.random() < pairs_p:
            seq.append(c ^ 1)
        else:
            seq.append(int(rng.choice([x for x in range(k) if x != c])))
    return np.array(seq)


def test_uniform_switching_gives_no_meta_states():
    flow = context_flow(_sequence(0.0), 6)
    assert flow.trace() == 0 and flow.sum() == 20000
    np.testing.assert_array_equal(agglomerate(flow, 2.0), np.arange(6))


def test_planted_pairs_become_meta_states():
    groups = agglomerate(context_flow(_sequence(0.6), 6), 2.0)
    np.testing.assert_array_equal(groups, [0, 0, 1, 1, 2, 2])


def test_levels_compose_and_unknown_labels_are_skipped():
    seq = _sequence(0.6)
    seq[::50] = -1
    maps = meta_levels(seq, 6, 3, 2.0)
    assert len(maps) == 2
    np.testing.assert_array_equal(maps[0], [0, 0, 1, 1, 2, 2])
    # the three meta-states switch uniformly: the third level repeats the second
    np.testing.assert_array_equal(maps[1], [0, 1, 2])
