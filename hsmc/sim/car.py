"""gymnasium's classic-control ``MountainCarContinuous-v0`` with its engine power switching
among a few values: a second physics-engine world, one that no issue names, kept as a
test of the mechanisms built for the pendulum.

The context is *the power*: how much velocity a unit of force buys (velocity += force *
power - 0.0025 cos(3 x)). Gravity, the hills and the walls are the same in every context,
so the power never shows in one observation, only in how the velocity answers the force,
an effect of a few 1e-4 per step against a velocity range of +-0.07. The motor is the
force command (``motor_kind = "command"``); the sensor is (position, velocity). The
policy is a smooth random force; the car rocks in the valley, wider with more power.
The velocity (channel 1) is the rate the force acts on, so the world declares it as its
change channel (``LearnerConfig.change_channels``), as the pendulum declares theta-dot.

gymnasium is the optional ``worlds`` extra, imported when the world is made.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .switching import CommandWorld, SmoothPolicy, StickySwitch, gym_env

__all__ = ["CarConfig", "CarWorld"]


@dataclass(frozen=True)
class CarConfig:
    """The engine powers the car's ``power`` switches among, and the force policy
    (gymnasium clips the force to +-1)."""

    powers: tuple[float, ...] = (0.0008, 0.0015, 0.003)
    dwell: float = 1000.0  # mean steps between power switches
    force_sigma: float = 1.0  # stationary std of the force commands before clipping
    force_a: float = 0.95  # command correlation per step (time constant 20 steps)
    noise: tuple[float, float] = (0.005, 0.0005)  # on position and on velocity

    def __post_init__(self) -> None:
        if len(self.powers) < 2 or not all(p > 0 for p in self.powers):
            raise ValueError(f"the car needs >= 2 powers, all > 0, got {self.powers}")


def make_env() -> Any:
    """The unwrapped ``MountainCarContinuous-v0`` (``power`` changes between steps)."""
    return gym_env("MountainCarContinuous-v0", "car")


@dataclass
class CarWorld(CommandWorld):
    """A seeded, chunk-invariant stream of car steps: motor (n, 1) force, sensor (n, 2)
    (position, velocity), config = the power index (``d`` holds the power)."""

    config: CarConfig = field(default_factory=CarConfig)
    seed: int = 0
    change_channels = (1,)  # the velocity: its change is what the force and power make

    def __post_init__(self) -> None:
        cfg = self.config
        s_switch, s_policy, s_sensor, s_init = np.random.SeedSequence(self.seed).spawn(4)
        self._switch = StickySwitch(len(cfg.powers), cfg.dwell, s_switch)
        self._policy = SmoothPolicy(1, cfg.force_sigma, cfg.force_a, s_policy)
        self._rng_sensor = np.random.default_rng(s_sensor)
        self._env = make_env()
        self._env.reset(seed=int(np.random.default_rng(s_init).integers(2**31)))
        self._dt = 1.0  # the engine has no time step of its own: one step, one second

    def _advance(self, n, label, switched):
        cfg = self.config
        env = self._env
        force = np.clip(self._policy.step(n), -1.0, 1.0)
        power = np.asarray(cfg.powers, dtype=float)[label]
        obs = np.empty((n, 2))
        act = force.astype(np.float32)
        for i in range(n):  # the engine steps one sample at a time
            env.power = float(power[i])
            obs[i] = env.step(act[i])[0]
        sensor = obs + self._rng_sensor.normal(0.0, 1.0, (n, 2)) * np.asarray(cfg.noise)
        return force, sensor, power
