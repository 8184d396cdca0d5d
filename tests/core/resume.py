"""One check for the job tests: a learner saved at the first batch where ``when`` holds
and restored gives the estimates of the run that never stopped."""

from collections.abc import Callable

import numpy as np

from hsmc import Learner, LearnerConfig


def assert_resume_exact(chunk, cfg: LearnerConfig, when: Callable[[Learner], bool],
                        what: str) -> Learner:
    """Feed ``chunk`` in batches of 100; cut where ``when(learner)`` first holds (``what``
    names it in the failure); return the restored learner, checked to continue with the
    uninterrupted run's contexts."""
    n = len(chunk.motor)
    ref = Learner(cfg)
    a = [ref.learn_many(chunk.motor[i:i + 100], chunk.sensor[i:i + 100])
         for i in range(0, n, 100)]
    lr = Learner(cfg)
    cut = None
    for i in range(0, n, 100):
        lr.learn_many(chunk.motor[i:i + 100], chunk.sensor[i:i + 100])
        if when(lr):
            cut = i + 100
            break
    assert cut is not None, f"no {what} in the stream"
    again = Learner.from_snapshot(lr.snapshot())
    assert when(again), f"the restored learner lost its {what}"
    b = [again.learn_many(chunk.motor[i:i + 100], chunk.sensor[i:i + 100])
         for i in range(cut, n, 100)]
    np.testing.assert_array_equal(np.vstack([e.contexts for e in b]),
                                  np.vstack([e.contexts for e in a])[cut:])
    return again
