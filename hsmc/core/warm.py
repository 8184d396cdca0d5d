"""Compile every numba kernel once, at install, so that no process compiles one while
samples queue behind it (numba caches each on disk after its first compile)."""

from __future__ import annotations

import numpy as np

from .config import LearnerConfig
from .contexts import load_kernels
from .learner import Learner

__all__ = ["warm_kernels"]

WARM_SAMPLES = 3000  # the warm-up, a first partition in effect, and samples under it


def warm_kernels() -> None:
    """The job's kernels (:func:`~hsmc.core.contexts.load_kernels`), then the per-sample
    ones (prototype updates, windowed counts, the change detector, the estimates). Those
    compile on first use with the argument types the learner gives them, so a learner is
    run over a short planted stream (a heading walk and two readings of it). Measured in
    a fresh install: ``load_kernels`` alone left four kernels to compile in the first
    stream, which then took 8.6 s for 6 000 samples, against 0.6 s after this."""
    load_kernels()
    rng = np.random.default_rng(0)
    heading = np.cumsum(rng.normal(0.0, 0.05, (WARM_SAMPLES, 1)), axis=0)
    reading = np.hstack([np.sin(heading), np.cos(heading)])
    reading += rng.normal(0.0, 0.01, reading.shape)
    learner = Learner(LearnerConfig())
    for i in range(0, WARM_SAMPLES, 100):
        learner.learn_many(heading[i:i + 100], reading[i:i + 100])
    # and as the service passes them on: read-only views of a message's bytes, which numba
    # types apart (``hsmc.wire`` checks its own arrays with the same kernel)
    for a in range(0, 200, 100):
        motor, sensor = (np.frombuffer(x[a:a + 100].tobytes()).reshape(100, -1)
                         for x in (heading, reading))
        learner.learn_many(motor, sensor)
