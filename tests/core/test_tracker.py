"""Likelihood tracking and stable ids: the filter's predictive probabilities, carrying the
posterior over to a new partition, and matching contexts by overlap."""

import numpy as np
import pytest

from hsmc.core.contexts import ContextModels
from hsmc.core.tracker import IdTable, local_index, match_ids, remap_posterior, track


def test_local_index_finds_ids_and_marks_the_rest():
    assert local_index(np.array([5, 2, 9]), np.array([9, 5, 7, -1, 2])).tolist() == \
        [2, 0, -1, -1, 1]
    assert local_index(np.zeros(0, dtype=np.int64), np.array([1, 2])).tolist() == [-1, -1]


def test_one_context_predicts_stay_or_switch_in_bits():
    trans = np.array([[[0.0], [0.8], [0.2]], [[0.5], [0.0], [0.5]], [[0.9], [0.1], [0.0]]])
    entry = np.array([[0.2], [0.3], [0.5]])
    m = ContextModels(trans, entry, np.array([1.0]), switch=0.1)
    prev, cur = np.array([0, 1, 2]), np.array([1, 2, 0])
    post, lp, last = track(m, np.array([1.0]), prev, cur)
    expected = np.log2(0.9 * trans[prev, cur, 0] + 0.1 * entry[cur, 0])
    np.testing.assert_allclose(lp, expected, rtol=1e-12)
    np.testing.assert_allclose(post, 1.0)
    np.testing.assert_allclose(last, [1.0])


def test_the_posterior_follows_the_context_that_predicts():
    # context 0 moves 0 -> 1 -> 0, context 1 moves 0 -> 2 -> 0
    trans = np.full((3, 3, 2), 0.01)
    trans[0, 1, 0] = trans[1, 0, 0] = trans[0, 2, 1] = trans[2, 0, 1] = 0.98
    entry = np.full((3, 2), 1 / 3)
    m = ContextModels(trans, entry, np.array([0.5, 0.5]), switch=0.05)
    seq = np.array([0, 1, 0, 1, 0, 2, 0, 2, 0])
    post, _, _ = track(m, np.array([0.5, 0.5]), seq[:-1], seq[1:])
    assert post[3].argmax() == 0 and post[3, 0] > 0.99
    assert post[-1].argmax() == 1 and post[-1, 1] > 0.99


def test_remap_posterior_goes_through_the_overlap():
    out = remap_posterior(np.array([0.9, 0.1]), np.array([[10.0, 0.0, 0.0], [0.0, 3.0, 1.0]]))
    raw = np.array([0.9, 0.075, 0.025]) + 1e-3
    np.testing.assert_allclose(out, raw / raw.sum())
    np.testing.assert_allclose(remap_posterior(np.zeros(0), np.ones((0, 4))), 0.25)
    np.testing.assert_allclose(remap_posterior(np.array([1.0]), np.zeros((1, 2))), 0.5)


def test_match_ids_keeps_persisting_contexts_and_numbers_new_ones():
    table = IdTable(np.array([3, 7]), next_id=8)
    old = np.array([3] * 40 + [7] * 40 + [-1] * 10)  # public ids of the window transitions
    # the new partition lists the old 7 first, splits the old 3 into 60/40 shares: the
    # larger share keeps 3, and a context on the unknown transitions is new
    new = np.array([1] * 24 + [2] * 16 + [0] * 40 + [3] * 10)
    tab, added, retired, overlap = match_ids(table, old, new, 4)
    assert tab.ids.tolist() == [7, 3, 8, 9] and tab.next_id == 10
    assert added == [8, 9] and retired == []
    np.testing.assert_array_equal(overlap, [[0, 24, 16, 0], [40, 0, 0, 0]])


def test_match_ids_needs_a_jaccard_of_three_tenths():
    table = IdTable(np.array([0]), next_id=1)
    old = np.zeros(100, dtype=np.int64)
    # the old context split 25/75: the larger share keeps its id (Jaccard 0.75)
    tab, added, retired, _ = match_ids(table, old, np.array([0] * 25 + [1] * 75), 2)
    assert tab.ids.tolist() == [1, 0] and added == [1] and retired == []
    # split in four quarters: the best Jaccard is 25 / 100 < 0.3, so no share keeps it
    tab, added, retired, _ = match_ids(table, old, np.arange(100) % 4, 4)
    assert tab.ids.tolist() == [1, 2, 3, 4] and added == [1, 2, 3, 4] and retired == [0]


def test_a_context_born_in_the_window_is_matched_on_its_own_span():
    """A new wall's context (id 5) took over its transitions late: the earlier ones carry
    the id in effect before it existed (1). The next partition gives the wall all of them
    (new context 1). Id 5 holds 25 of its 100 transitions: a Jaccard of 0.25 over the
    window, under the 0.3 a match needs, but 25 / 25 over the span since 5's first
    transition, so it keeps id 5 (on translate5-appear seed 0, wall 4 was renamed so)."""
    table = IdTable(np.array([1, 5]), next_id=6)
    wall = np.arange(200) % 2 == 1  # the new wall's 100 transitions, among another's
    new = wall.astype(np.int64)  # the next partition: 0 the other configuration, 1 the wall
    late = np.ones(200, dtype=np.int64)
    late[150:][wall[150:]] = 5  # 5 from transition 151 on: the wall's last 25
    tab, added, retired, _ = match_ids(table, late, new, 2)
    assert tab.ids.tolist() == [1, 5] and added == [] and retired == []
    # the same 25 transitions at the window's start: the whole window is its span
    early = np.ones(200, dtype=np.int64)
    early[:50][wall[:50]] = 5
    tab, added, retired, _ = match_ids(table, early, new, 2)
    assert tab.ids.tolist() == [1, 6] and added == [6] and retired == [5]


@pytest.mark.parametrize("k_new", [1, 3])
def test_first_partition_gets_fresh_ids(k_new):
    tab, added, retired, overlap = match_ids(IdTable(), np.full(6, -1), np.arange(6) % k_new,
                                             k_new)
    assert tab.ids.tolist() == list(range(k_new)) and added == list(range(k_new))
    assert retired == [] and overlap.shape == (0, k_new)


def test_track_compiled_and_numpy_reference_agree():
    rng = np.random.default_rng(3)
    trans = rng.random((20, 20, 3)) + 1e-3
    trans /= trans.sum(1, keepdims=True)
    entry = rng.random((20, 3))
    entry /= entry.sum(0, keepdims=True)
    m = ContextModels(trans, entry, np.array([0.2, 0.3, 0.5]), switch=0.05)
    prev, cur = rng.integers(0, 20, 500), rng.integers(0, 20, 500)
    a = track(m, np.full(3, 1 / 3), prev, cur)
    b = track(m, np.full(3, 1 / 3), prev, cur, compiled=False)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x, y, rtol=1e-10, atol=1e-12)
    for x, y in zip(a, track(m, np.full(3, 1 / 3), prev, cur), strict=True):
        np.testing.assert_array_equal(x, y)


def test_track_with_commands_filters_the_factors_of_the_destination_states():
    rng = np.random.default_rng(4)
    p, u, k = 6, 3, 2
    trans = rng.random((p * u, p, k)) + 1e-3
    trans /= trans.sum(1, keepdims=True)
    entry = rng.random((p, k))
    entry /= entry.sum(0, keepdims=True)
    m = ContextModels(trans, entry, np.array([0.4, 0.6]), switch=0.05, commands=u)
    prev, cur = rng.integers(0, p * u, 300), rng.integers(0, p * u, 300)
    from hsmc.core.recursion import forward

    ref_post, ref_z = forward(*m.factors(prev, cur), np.full(k, 0.5))
    post, lp, _ = track(m, np.full(k, 0.5), prev, cur)
    np.testing.assert_allclose(post, ref_post, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(lp, ref_z / np.log(2.0), rtol=1e-12)
