"""Metrics of a changing world: accuracy over time, detection latency, id recall."""

import numpy as np

from hsmc.evaluation import openworld


def test_metrics_of_a_changing_world():
    # phases of 3 000 samples: {0, 2}, then {0, 1}, then {0, 2} again (alternating)
    odd = np.arange(9000) % 2 == 1
    truth = np.zeros(9000, dtype=int)
    truth[odd & ((np.arange(9000) < 3000) | (np.arange(9000) >= 6000))] = 2
    truth[odd & (np.arange(9000) >= 3000) & (np.arange(9000) < 6000)] = 1
    labels = truth.copy()
    assert openworld.ari_curve(truth, labels, 3000) == [1.0, 1.0, 1.0]
    assert openworld.detection_latency(truth, labels, start=1000) == {1: 0}
    late = labels.copy()
    late[3000:4000][truth[3000:4000] == 1] = 0  # 1 borrows 0's context for 1 000 samples
    # the onset is where its own context begins ...
    assert openworld.detection_latency(truth, late, start=1000) == {1: 1000}
    # ... a trailing window confirms it only once 80 % of its 2 000 samples are its own
    lat = openworld.confirmed_latency(truth, late, start=1000)[1]
    assert 2500 <= lat <= 3000
    brief = labels.copy()
    brief[5000:6000][truth[5000:6000] == 1] = 0  # its own context is held for 2 000 only
    assert openworld.detection_latency(truth, brief, start=1000) == {1: None}
    assert openworld.id_recall(truth, labels, [3000, 6000], settle=1000) == 1.0
    renamed = labels.copy()
    renamed[6000:][truth[6000:] == 2] = 7
    assert openworld.id_recall(truth, renamed, [3000, 6000], settle=1000) == 0.0
    assert openworld.largest_share(np.r_[np.zeros(98), np.ones(2)].astype(int)) == 0.98
