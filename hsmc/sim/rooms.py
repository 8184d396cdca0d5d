"""A point robot driven by velocity commands in one of three rectangular rooms of
different size, sensing the four walls with range sensors, and now and then *kidnapped*:
carried to a random place in another room.

The context is *which room*. A room shows in how the ranges add up (up + down = its
height, left + right = its width) and in where the robot stops at a wall, but the ranges
are capped at ``max_range``: in a room larger than the cap the middle looks the same as
the middle of another large room, and only reaching a wall tells them apart. The motor is
a command (``motor_kind = "command"``).

Vectorized: within one stay in a room the position is a reflected free walk of the
executed velocities; a kidnap starts a new walk from a uniform landing point. Segments
are found with one ``maximum.accumulate``, as the wall world finds its configurations.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .switching import CommandWorld, SmoothPolicy, StickySwitch, fold

__all__ = ["RoomsConfig", "RoomsWorld", "ranges"]


@dataclass(frozen=True)
class RoomsConfig:
    """Parameters of the rooms world: ``rooms`` as (width, height) in metres."""

    rooms: tuple[tuple[float, float], ...] = ((2.0, 3.0), (3.0, 4.0), (4.0, 2.5))
    max_range: float = 3.0
    dwell: float = 1000.0  # mean steps between kidnaps
    command_sigma: float = 1.0  # stationary std of the velocity commands, m/s
    command_a: float = 0.9  # command correlation per step (time constant 10 steps)
    motor_noise: float = 0.1  # executed velocity = command + this noise, m/s
    sensor_noise: float = 0.02  # on each range, m
    dt: float = 0.1

    def __post_init__(self) -> None:
        if len(self.rooms) < 2:
            raise ValueError("the rooms world needs at least 2 rooms")
        if not all(w > 0 and h > 0 for w, h in self.rooms):
            raise ValueError(f"room sizes must be > 0, got {self.rooms}")
        if not self.max_range > 0 or not self.dt > 0:
            raise ValueError("max_range and dt must be > 0")


def ranges(pos: np.ndarray, size: np.ndarray, max_range: float) -> np.ndarray:
    """(n, 4) noise-free ranges up, down, left, right from positions (n, 2) in rooms of
    size (n, 2) = (width, height), capped at ``max_range``."""
    x, y, w, h = pos[:, 0], pos[:, 1], size[:, 0], size[:, 1]
    return np.minimum(np.column_stack([h - y, y, x, w - x]), max_range)


@dataclass
class RoomsWorld(CommandWorld):
    """A seeded, chunk-invariant stream of rooms steps: motor (n, 2) velocity commands,
    sensor (n, 4) ranges, config = the room (``d`` holds its width)."""

    config: RoomsConfig = field(default_factory=RoomsConfig)
    seed: int = 0

    def __post_init__(self) -> None:
        cfg = self.config
        s_switch, s_policy, s_motor, s_sensor, s_land = np.random.SeedSequence(self.seed).spawn(5)
        self._switch = StickySwitch(len(cfg.rooms), cfg.dwell, s_switch)
        self._policy = SmoothPolicy(2, cfg.command_sigma, cfg.command_a, s_policy)
        self._rng_motor = np.random.default_rng(s_motor)
        self._rng_sensor = np.random.default_rng(s_sensor)
        self._rng_land = np.random.default_rng(s_land)
        size = np.asarray(cfg.rooms[self._switch.current])
        self._free = self._rng_land.uniform(0.0, 1.0, 2) * size  # unfolded walk of this stay
        self._dt = cfg.dt

    def _advance(self, n, label, kidnapped):
        cfg = self.config
        u = self._policy.step(n)
        move = (u + self._rng_motor.normal(0.0, cfg.motor_noise, (n, 2))) * cfg.dt
        size = np.asarray(cfg.rooms, dtype=float)[label]
        land = self._rng_land.uniform(0.0, 1.0, (n, 2)) * size  # used at kidnaps only
        cum = np.cumsum(move, axis=0)
        start = np.where(kidnapped, np.arange(n), -1)
        np.maximum.accumulate(start, out=start)
        seg = np.maximum(start, 0)
        # free walk: landing point + moves since the kidnap, or the carried walk + moves
        free = np.where((start >= 0)[:, None], land[seg] + cum - cum[seg], self._free + cum)
        if n:
            self._free = free[-1].copy()
        pos = fold(free, 0.0, size)
        sensor = ranges(pos, size, cfg.max_range)
        sensor = sensor + self._rng_sensor.normal(0.0, cfg.sensor_noise, (n, 4))
        return u, sensor, size[:, 0]
