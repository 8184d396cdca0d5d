"""The ground truth a run is scored against: the simulator's configuration index, or in
the continuous world (configuration -1) the wall distance in equal bins. ``hsmc eval``
and ``hsmc score`` label it with the same function."""

from __future__ import annotations

import numpy as np

__all__ = ["N_BINS", "distance_bins"]

N_BINS = 10  # bins of the continuous wall distance (0.2 m over the default 1-3 m)


def distance_bins(d: np.ndarray, distance_range: tuple[float, float],
                  n_bins: int = N_BINS) -> np.ndarray:
    """Index (0..n_bins-1) of the equal-width bin of ``distance_range`` holding each
    distance; distances outside the range fall in the first or last bin."""
    lo, hi = distance_range
    return np.digitize(np.asarray(d), np.linspace(lo, hi, n_bins + 1)[1:-1])
