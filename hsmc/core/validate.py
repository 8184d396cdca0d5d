"""Input checks for the learner: bad input raises ValueError naming the field, before any
state changes."""

from __future__ import annotations

import math

import numpy as np

from .jit import COMPILED, njit

__all__ = ["all_finite", "check_batch"]


def _as_matrix(name: str, a) -> np.ndarray:
    try:
        m = np.asarray(a, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: not a numeric array ({exc})") from None
    if m.ndim == 1:
        raise ValueError(f"{name}: expected a 2-D array (n, dim), got shape {m.shape}; "
                         "use learn_one for a single sample")
    if m.ndim != 2:
        raise ValueError(f"{name}: expected a 2-D array (n, dim), got shape {m.shape}")
    if m.shape[1] < 1:
        raise ValueError(f"{name}: dimension must be >= 1")
    if not all_finite(m):
        bad = int((~np.isfinite(m)).any(axis=1).argmax())
        raise ValueError(f"{name}: non-finite value (NaN or inf) in row {bad}")
    return m


@njit(cache=True, nogil=True)
def _all_finite(m):  # pragma: no cover - compiled
    # np.isfinite(m).all(), stopping at the first bad value
    for i in range(m.shape[0]):
        for j in range(m.shape[1]):
            if not np.isfinite(m[i, j]):
                return False
    return True


SMALL = 64  # values checked in Python: a numpy call costs four times as much on one sample


def all_finite(a: np.ndarray) -> bool:
    """Whether every value of ``a`` is finite. Every batch asks, and every wire message
    (``hsmc.wire``: a fleet's are single samples, 10 000 a second): a few values through
    ``math``, a float64 array in one compiled pass, anything else by numpy."""
    if a.size <= SMALL:
        return all(map(math.isfinite, a.ravel().tolist()))
    m = a if a.ndim == 2 else a.reshape(1, -1)
    if COMPILED and m.dtype == np.float64:
        return bool(_all_finite(m))
    return bool(np.isfinite(m).all())


def check_batch(motor, sensor, dims: tuple[int, int] | None) -> tuple[np.ndarray, np.ndarray]:
    """Validated float copies of a batch; ``dims`` are the stream's (dm, ds) once known."""
    m = _as_matrix("motor", motor)
    s = _as_matrix("sensor", sensor)
    if len(m) == 0:
        raise ValueError("motor: empty batch")
    if len(m) != len(s):
        raise ValueError(f"sensor: {len(s)} rows but motor has {len(m)}")
    if dims is not None:
        for name, arr, want in (("motor", m, dims[0]), ("sensor", s, dims[1])):
            if arr.shape[1] != want:
                raise ValueError(f"{name}: dimension changed from {want} to {arr.shape[1]}")
    return m, s
