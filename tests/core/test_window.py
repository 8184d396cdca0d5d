"""The ring buffer of duplicate-free states and the graphs built from it."""

import numpy as np

from hsmc.core.window import TransitionWindow, state_graph, transition_graph


def test_ring_buffer_keeps_the_last_states_in_order():
    w = TransitionWindow(5)
    assert w.last == -1 and len(w.ordered()[0]) == 0
    w.extend(np.array([0, 1, 2]), np.array([10, 11, 12]))
    w.extend(np.array([3, 4, 5, 6, 7]), np.array([13, 14, 15, 16, 17]))
    states, labels = w.ordered()
    assert states.tolist() == [3, 4, 5, 6, 7] and labels.tolist() == [13, 14, 15, 16, 17]
    assert w.total == 8 and w.last == 7
    assert w.oldest(2).tolist() == [3, 4] and w.oldest(99).tolist() == [3, 4, 5, 6, 7]


def test_a_batch_longer_than_the_window_keeps_its_tail_and_counts_everything():
    w = TransitionWindow(4)
    w.extend(np.arange(10), np.arange(10) * 2)
    assert w.ordered()[0].tolist() == [6, 7, 8, 9] and w.total == 10
    w.extend(np.array([], dtype=np.int64), np.array([], dtype=np.int64))
    assert w.total == 10


def test_state_dict_round_trip_continues_identically():
    a = TransitionWindow(6)
    a.extend(np.arange(9) % 4, np.arange(9))
    b = TransitionWindow(6)
    b.load_state(a.state_dict())
    for w in (a, b):
        w.extend(np.array([3, 1]), np.array([-1, 5]))
    for x, y in zip(a.ordered(), b.ordered(), strict=True):
        np.testing.assert_array_equal(x, y)
    assert a.total == b.total == 11 and a.last == b.last == 1


def test_state_graph_counts_transitions():
    g = state_graph(np.array([0, 1, 0, 1, 2]), 3).toarray()
    expected = np.zeros((3, 3))
    expected[0, 1], expected[1, 0], expected[1, 2] = 2, 1, 1
    np.testing.assert_array_equal(g, expected)


def test_transition_graph_nodes_are_observed_transitions():
    # transitions (0,1) (1,2) (2,1) (1,2): three nodes, edges (0,1)->(1,2)->(2,1)->(1,2)
    g, node = transition_graph(np.array([0, 1, 2, 1, 2]), 3)
    assert node.tolist() == [0, 1, 2, 1]
    expected = np.zeros((3, 3))
    expected[0, 1] = expected[1, 2] = expected[2, 1] = 1
    np.testing.assert_array_equal(g.toarray(), expected)
