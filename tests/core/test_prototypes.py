"""Prototype states: nearest-center assignment, the warm-up seeding, mini-batch updates with
a count cap, the running feature scale, and the state dict."""

import numpy as np

from hsmc.core.prototypes import Prototypes, nearest


def clusters(n=300, seed=0):
    rng = np.random.default_rng(seed)
    means = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 50.0]])
    lab = rng.integers(0, 3, n)
    return means[lab] + rng.normal(0, 0.3, (n, 2)), lab, means


def test_nearest_is_the_brute_force_argmin():
    rng = np.random.default_rng(1)
    x, c = rng.normal(size=(200, 3)), rng.normal(size=(9, 3))
    brute = ((x[:, None, :] - c[None, :, :]) ** 2).sum(-1).argmin(1)
    np.testing.assert_array_equal(nearest(x, c), brute)
    np.testing.assert_array_equal(nearest(x, c, (c * c).sum(1)), brute)


def test_warmup_finds_the_clusters_in_raw_coordinates():
    x, lab, means = clusters()
    p = Prototypes(3, seed=0)
    assert not p.ready
    p.fit_warmup(x)
    order = np.argsort(p.centers[:, 0] + p.centers[:, 1] * 100)  # (0,0), (10,0), (0,50)
    np.testing.assert_allclose(p.centers[order], means, atol=0.1)
    assert p.counts.sum() == len(x) + 3  # one count per sample plus one each
    states = p.classify(x)
    assert len(set(zip(states.tolist(), lab.tolist(), strict=True))) == 3  # one-to-one
    np.testing.assert_allclose(p.scale, x.std(0), rtol=1e-12)


def test_too_few_distinct_samples_duplicate_prototypes():
    x = np.repeat(np.array([[0.0, 1.0], [2.0, 3.0]]), 50, axis=0)
    p = Prototypes(5, seed=0)
    p.fit_warmup(x)
    assert p.centers.shape == (5, 2)
    assert {tuple(c) for c in np.round(p.centers, 9)} == {(0.0, 1.0), (2.0, 3.0)}


def test_update_moves_winners_by_the_capped_count_and_refreshes_the_scale():
    x, _, _ = clusters()
    p = Prototypes(3, count_cap=150.0, seed=0)
    p.fit_warmup(x)
    before, counts = p.centers.copy(), p.counts.copy()
    target = before[0] + np.array([1.0, -2.0])
    batch = np.repeat(target[None, :], 20, axis=0)
    p.update(batch, np.zeros(20, dtype=np.int64))
    n = min(counts[0] + 20, 150.0)
    np.testing.assert_allclose(p.centers[0], before[0] + 20 * (target - before[0]) / n)
    np.testing.assert_array_equal(p.centers[1:], before[1:])  # losers do not move
    assert p.counts[0] == n and np.array_equal(p.counts[1:], counts[1:])
    seen = np.vstack([x, batch])
    np.testing.assert_allclose(p.mean, seen.mean(0), rtol=1e-10)
    np.testing.assert_allclose(p.scale, seen.std(0), rtol=1e-10)


def test_state_dict_round_trip_classifies_the_same():
    x, _, _ = clusters()
    p = Prototypes(6, seed=2)
    p.fit_warmup(x[:200])
    p.update(x[200:], p.classify(x[200:]))
    q = Prototypes(6, seed=2)
    q.load_state(p.state_dict())
    np.testing.assert_array_equal(p.classify(x), q.classify(x))
    np.testing.assert_array_equal(p.centers, q.centers)


def test_nearest_gives_the_bits_of_the_undoubled_formula():
    """nearest() multiplies by the doubled centers; doubling is exact, so the compared
    values (and so every tie) are those of |c|^2 - 2 x.c."""
    rng = np.random.default_rng(2)
    for d in (1, 2, 5):
        x = rng.normal(size=(300, d)) * 7
        c = np.vstack([rng.normal(size=(40, d)), np.zeros((2, d))])  # with an exact tie
        c[-1] = c[3]
        sq = (c * c).sum(1)
        ref = np.argmin(sq[None, :] - 2.0 * (x @ c.T), axis=1)
        np.testing.assert_array_equal(nearest(x, c, sq), ref)
        assert not (nearest(x, c, sq) == len(c) - 1).any()  # a tie goes to the first


def test_many_samples_are_classified_in_chunks_with_the_same_result():
    """A window re-read (tens of thousands of samples) goes through fixed chunks of rows:
    every chunk, the last partial one included, gives the brute-force nearest center."""
    from hsmc.core.prototypes import CHUNK

    rng = np.random.default_rng(3)
    n = 2 * CHUNK + 17  # two whole chunks and a partial one
    x, c = rng.normal(size=(n, 2)) * 3, rng.normal(size=(25, 2))
    brute = ((x[:, None, :] - c[None, :, :]) ** 2).sum(-1).argmin(1)
    got = nearest(x, c)
    assert len(got) == n
    np.testing.assert_array_equal(got, brute)
    np.testing.assert_array_equal(nearest(x[: CHUNK + 1], c), brute[: CHUNK + 1])
