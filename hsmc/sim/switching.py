"""Pieces the command-driven worlds share: a sticky context switch, a smooth random
exploration policy, reflection at limits, the stepping frame (``CommandWorld``) and the
one way the engine-driven worlds open their gymnasium environment (:func:`gym_env`).
All vectorized and chunk-invariant: each draws from its own random stream one fixed
number of values per step and carries its state across calls, so ``step(10)`` twice
equals ``step(20)`` once."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.signal import lfilter

from .wall import Chunk

__all__ = ["StickySwitch", "SmoothPolicy", "fold", "CommandWorld", "gym_env"]


def gym_env(env_id: str, world: str) -> Any:
    """The unwrapped gymnasium environment ``env_id`` (no time limit; its physical
    parameters are plain attributes a world changes between steps). gymnasium is the
    optional ``worlds`` extra: without it, one ImportError that says how to install it."""
    try:
        import gymnasium as gym
    except ImportError:
        raise ImportError(f"the {world} world needs gymnasium: pip install -e '.[worlds]' "
                          "(or pip install 'hsmc[worlds]')") from None
    return gym.make(env_id).unwrapped


def fold(x: np.ndarray, lo: np.ndarray | float, hi: np.ndarray | float) -> np.ndarray:
    """Map a free walk into [lo, hi] by reflection at both ends (exact in distribution
    for a reflected walk, and one vectorized expression instead of a loop)."""
    width = np.asarray(hi) - np.asarray(lo)
    y = np.mod(x - lo, 2 * width)
    return lo + np.where(y > width, 2 * width - y, y)


class StickySwitch:
    """The hidden context: stays with probability 1 - 1/dwell a step, else jumps to one of
    the *other* contexts uniformly (so every switch is a real change, and the mean dwell
    is exactly ``dwell`` steps). The label after t switches is the start label plus the sum
    of the switch offsets modulo k: one cumsum, no loop."""

    def __init__(self, k: int, dwell: float, seed: np.random.SeedSequence) -> None:
        if k < 2:
            raise ValueError(f"a switching world needs k >= 2 contexts, got {k}")
        if not dwell >= 1.0:
            raise ValueError(f"dwell must be >= 1 step, got {dwell}")
        init, switch, offset = (np.random.default_rng(s) for s in seed.spawn(3))
        self.k, self.p = int(k), 1.0 / float(dwell)
        self._switch, self._offset = switch, offset
        self.current = int(init.integers(k))

    def step(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(labels (n,), switched (n,) bool: the label changed at that step)."""
        switched = self._switch.random(n) < self.p
        off = self._offset.integers(1, self.k, size=n)  # 1..k-1: never the same context
        labels = (self.current + np.cumsum(np.where(switched, off, 0))) % self.k
        if n:
            self.current = int(labels[-1])
        return labels.astype(np.int64), switched


class SmoothPolicy:
    """Random exploration commands: an Ornstein-Uhlenbeck process per motor dimension
    (u_t = a u_{t-1} + sqrt(1 - a^2) sigma e_t, stationary std ``sigma``, correlation time
    1 / (1 - a) steps), so a command persists long enough for its effect on the sensors to
    show, as a babbling robot's would."""

    def __init__(self, dim: int, sigma: float, a: float, seed: np.random.SeedSequence) -> None:
        if not 0.0 <= a < 1.0:
            raise ValueError(f"policy correlation a must be in [0, 1), got {a}")
        init, noise = (np.random.default_rng(s) for s in seed.spawn(2))
        self.dim, self.sigma, self.a = int(dim), float(sigma), float(a)
        self._noise = noise
        self._last = init.normal(0.0, sigma, dim)

    def step(self, n: int) -> np.ndarray:
        """(n, dim) commands."""
        e = self._noise.normal(0.0, self.sigma * np.sqrt(1.0 - self.a ** 2), (n, self.dim))
        if n == 0:
            return e
        u = lfilter([1.0], [1.0, -self.a], e, axis=0, zi=(self.a * self._last)[None, :])[0]
        self._last = u[-1].copy()
        return u


class CommandWorld:
    """The frame of a command-driven world: ``step(n)`` checks n, draws the context labels
    and stamps seq and t; a world only says how its motor, sensor and parameter follow
    (``_advance``). Subclasses set ``_switch`` (a :class:`StickySwitch`) and ``_dt``."""

    motor_kind = "command"
    change_channels: tuple[int, ...] = ()  # rate channels a command accelerates
    _switch: StickySwitch
    _dt: float
    _seq: int = 0

    @property
    def n_contexts(self) -> int:
        return self._switch.k

    def step(self, n: int) -> Chunk:
        """Advance n steps and return them."""
        if n < 0:
            raise ValueError("n must be >= 0")
        label, switched = self._switch.step(n)
        motor, sensor, param = self._advance(n, label, switched)
        seq = np.arange(self._seq, self._seq + n, dtype=np.int64)
        self._seq += n
        return Chunk(seq=seq, t=seq * self._dt, motor=motor, sensor=sensor, config=label,
                     d=np.asarray(param, dtype=float), phi=np.zeros(n))

    def _advance(self, n: int, label: np.ndarray,
                 switched: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(motor (n, dm), sensor (n, ds), the context's physical parameter (n,))."""
        raise NotImplementedError
