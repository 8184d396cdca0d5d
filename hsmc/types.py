"""Plain data records that cross module boundaries: what a sample batch and a truth batch
are, independent of how they travel (zenoh, MCAP, in-process)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SampleBatch", "TruthBatch"]


class _Steps:
    """n steps of one agent, as columns; ``seq`` (n,) int64 numbers the steps."""

    seq: np.ndarray

    def __len__(self) -> int:
        return len(self.seq)


@dataclass(frozen=True)
class SampleBatch(_Steps):
    """n sensorimotor samples: seq, t (n,) float64 seconds, motor (n, dm) and sensor
    (n, ds) float64; ``motor_kind``: what the publisher declares its motor channel to be
    ("position" or "command"; "" when it says nothing); ``change_channels``: the sensor
    channels it declares as rates a command accelerates (``LearnerConfig.change_channels``;
    empty when it says nothing)."""

    seq: np.ndarray
    t: np.ndarray
    motor: np.ndarray
    sensor: np.ndarray
    motor_kind: str = ""
    change_channels: tuple[int, ...] = ()


@dataclass(frozen=True)
class TruthBatch(_Steps):
    """The simulator's ground truth for n steps: seq, configuration index (-1 if
    continuous), wall distance d and wall normal angle phi."""

    seq: np.ndarray
    config: np.ndarray
    d: np.ndarray
    phi: np.ndarray
