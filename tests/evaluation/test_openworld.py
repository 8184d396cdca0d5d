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


def test_id_changes_count_renames_after_the_world_changes():
    # configuration 0 throughout; 1 appears at 4 000 and gets its own context (id 1)
    truth = np.zeros(12000, dtype=int)
    truth[4000:][np.arange(8000) % 2 == 1] = 1
    labels = truth.copy()
    onsets = openworld.detection_latency(truth, labels, start=4000)
    assert onsets == {1: 0}
    assert openworld.id_changes(truth, labels, 4000, onsets) == 0
    renamed = labels.copy()
    renamed[8000:][truth[8000:] == 1] = 5  # a later partition renames 1's context
    assert openworld.id_changes(truth, renamed, 4000, onsets) == 1
    both = renamed.copy()
    both[10000:][truth[10000:] == 0] = 7  # and 0's, once
    assert openworld.id_changes(truth, both, 4000, onsets) == 2
    # before its onset a configuration borrows others' ids: not counted
    late = labels.copy()
    late[4000:6000][truth[4000:6000] == 1] = 0
    late_onsets = openworld.detection_latency(truth, late, start=4000)
    assert late_onsets == {1: 2000}
    assert openworld.id_changes(truth, late, 4000, late_onsets) == 0

