"""A re-clustering's held-out scores read at most ``score_budget`` transitions of the
window: evenly spaced blocks of the interleaved folds, with every block since a detected
change. Below the budget the folds are the whole window's, bit for bit."""

import numpy as np
import pytest

from hsmc import Learner, LearnerConfig
from hsmc.core.heldout import Scorer, folds
from hsmc.core.recluster import recluster
from hsmc.evaluation.metrics import adjusted_rand
from hsmc.sim.wall import WallWorld, WorldConfig, parse_phases, preset

from .resume import assert_resume_exact


def _unbudgeted(n: int, chunk: int = 250):
    """The folds as they were before the budget: every fourth chunk held out."""
    chunk = max(1, min(chunk, n // 8 or 1))
    test = [(a, min(a + chunk, n)) for a in range(3 * chunk, n, 4 * chunk)]
    keep = np.ones(n, dtype=bool)
    for a, b in test:
        keep[a:b] = False
    return np.flatnonzero(keep), test


@pytest.mark.parametrize("n, budget", [(9, 12000), (100, 12000), (1001, 12000),
                                       (7999, 12000), (12000, 12000), (30001, None)])
def test_within_the_budget_the_folds_are_the_whole_windows(n, budget):
    train, spans = folds(n, budget=budget, recent=1500)
    ref_train, ref_spans = _unbudgeted(n)
    assert np.array_equal(train, ref_train) and spans == ref_spans


def _read(train, spans) -> np.ndarray:
    mask = np.zeros(30000, dtype=bool)
    mask[train] = True
    for a, b in spans:
        assert not mask[a:b].any()  # held out and trained on: never both
        mask[a:b] = True
    return mask


def test_a_long_window_reads_spaced_blocks_and_all_since_the_change():
    train, spans = folds(30000, budget=12000, recent=2600)
    read = _read(train, spans)
    assert read.sum() <= 12000 + 1000  # the budget, give or take one block of four chunks
    assert read[-2600:].all()  # every transition since the change is read
    assert len(spans) * 250 == (~np.isin(np.arange(30000), train) & read).sum()
    starts = np.flatnonzero(np.diff(read.astype(int)) == 1) + 1
    gaps = np.diff(np.concatenate(([0], starts)))
    assert read[:1000].all() and gaps.max() <= 3000  # spread over the whole window


def test_a_change_longer_than_half_the_budget_is_read_in_its_last_half():
    train, spans = folds(30000, budget=12000, recent=20000)
    read = _read(train, spans)
    assert read[-6000:].all() and read.sum() <= 13000 and read[:1000].any()


@pytest.fixture(scope="module")
def window():
    chunk = WallWorld(preset("translate5"), seed=0).step(34000)
    lr = Learner()
    for i in range(0, len(chunk.motor), 100):
        lr.learn_many(chunk.motor[i:i + 100], chunk.sensor[i:i + 100])
    states, _ = lr.window.ordered()
    return states, lr.config.n_prototypes, lr.protos.neighbours(lr.config.neighbours)


def test_the_budget_reads_less_and_chooses_the_same_contexts(window):
    """Measured on this window (translate5 seed 0, 30 000 transitions, a cold search):
    k = 5 both ways, ARI 1.000 between the two partitions; 12 000 of 30 000 read."""
    states, n, nbrs = window
    cheap = Scorer(states, n, LearnerConfig(), nbrs)
    assert len(cheap.train) + len(cheap.test) <= 13000
    parts = [recluster(states, n, LearnerConfig(score_budget=b), neighbours=nbrs)
             for b in (None, 12000)]
    assert parts[0].models.n_contexts == parts[1].models.n_contexts == 5
    assert adjusted_rand(parts[0].labels, parts[1].labels) > 0.98


def test_a_pending_change_job_on_a_budget_resumes_exactly():
    """A small budget (2 000 of a 6 000-transition window), so the jobs after the change
    (walls 2-4 appear at sample 9 000) read spaced blocks and all of the new walls."""
    c = WallWorld(WorldConfig(phases=parse_phases("9000:0,1;9000:0-4")), seed=0).step(18000)
    cfg = LearnerConfig(window=6000, score_budget=2000)
    assert_resume_exact(c, cfg, lambda lr: bool(lr.pending and lr.pending["recent"]
                                                and len(lr.pending["states"]) > 2000),
                        "change job on a budget pending")


def test_a_snapshot_from_before_the_budget_resumes_reading_the_whole_window():
    chunk = WallWorld(preset("translate5"), seed=0).step(3000)
    lr = Learner()
    lr.learn_many(chunk.motor, chunk.sensor)
    state = lr.state_dict()
    del state["meta"]["config"]["score_budget"]
    assert Learner.from_state(state).config.score_budget is None
    assert Learner.from_state(lr.state_dict()).config.score_budget == 12000
