"""Per-sample estimates from a block's filtered segments: duplicates carry the latest
transition's estimate, the posterior columns are the union of the ids in effect, and
consecutive blocks concatenate over the union of their ids."""

import numpy as np

from hsmc.core.estimate import assemble, concat, empty


def test_warm_up_estimates_are_empty():
    e = empty(4, 3, version=0)
    assert len(e) == 4 and e.contexts.shape == (4, 3) and e.posterior.shape == (4, 0)
    assert (e.states == -1).all() and (e.contexts == -1).all() and np.isnan(e.surprise).all()
    assert (e.version == 0).all() and e.context_ids.dtype == np.int64


def test_duplicates_carry_the_latest_transition_and_pay_the_duplicate_rate():
    states = np.array([4, 4, 5, 5, 6])
    move = np.array([False, False, True, False, True])  # samples 0-1 repeat the last state
    ids = np.array([7, 3])
    post = np.array([[0.6, 0.4], [0.1, 0.9]])  # one row per transition
    ctx = np.array([[7, 1], [3, 1]])
    start = (np.array([0.2, 0.8]), ids, np.array([3, 1]), 5)
    e = assemble(states, move, [(ids, post)], np.array([2.0, 3.0]), np.array([5, 6]), [ctx],
                 start, p_dup=0.25, n_levels=2)
    assert e.context_ids.tolist() == [3, 7]  # sorted
    np.testing.assert_allclose(e.posterior, [[0.8, 0.2], [0.8, 0.2], [0.4, 0.6], [0.4, 0.6],
                                             [0.9, 0.1]])
    assert e.contexts.tolist() == [[3, 1], [3, 1], [7, 1], [7, 1], [3, 1]]
    assert e.version.tolist() == [5, 5, 5, 5, 6]
    np.testing.assert_allclose(e.surprise, [2.0, 2.0, 2.0, 2.0, 3.0])
    np.testing.assert_allclose(e.surprise[~move], -np.log2(0.25))


def test_a_partition_taking_effect_mid_block_widens_the_columns():
    states = np.array([1, 2, 3])
    move = np.ones(3, dtype=bool)
    old, new = np.array([0, 1]), np.array([1, 2])
    posts = [(old, np.array([[0.5, 0.5]])), (new, np.array([[0.3, 0.7], [0.2, 0.8]]))]
    ctxs = [np.array([[0, 0]]), np.array([[2, 0], [2, 0]])]
    e = assemble(states, move, posts, np.ones(3), np.array([1, 2, 2]), ctxs,
                 (np.array([0.5, 0.5]), old, np.array([0, 0]), 1), 0.5, 2)
    assert e.context_ids.tolist() == [0, 1, 2]
    np.testing.assert_allclose(e.posterior, [[0.5, 0.5, 0.0], [0.0, 0.3, 0.7], [0.0, 0.2, 0.8]])


def test_concat_aligns_columns_on_the_union_of_ids():
    a = assemble(np.array([1]), np.array([True]), [(np.array([4]), np.array([[1.0]]))],
                 np.array([1.0]), np.array([1]), [np.array([[4]])],
                 (np.zeros(0), np.array([4]), np.array([-1]), 0), 0.5, 1)
    b = empty(2, 1, version=1)
    c = concat([a, b])
    assert len(c) == 3 and c.context_ids.tolist() == [4]
    np.testing.assert_allclose(c.posterior, [[1.0], [0.0], [0.0]])
    assert c.states.tolist() == [1, -1, -1] and c.version.tolist() == [1, 1, 1]
    assert concat([a]) is a
