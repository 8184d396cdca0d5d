"""gymnasium's classic-control ``Pendulum-v1``, a physics engine no one here wrote, with
its mass switching among a few values while a random policy applies torques.

The context is *the mass*. It never shows in one observation: only in how the angular
velocity answers a torque (the angular acceleration is 3 g / (2 l) sin(theta) +
3 / (m l^2) u, so the torque's effect scales with 1 / m), and at small torques gravity
dominates and every mass looks the same. The motor is the torque command
(``motor_kind = "command"``); the sensor is the engine's observation (cos theta,
sin theta, theta-dot). The policy is a smooth random torque minus a brake on theta-dot:
Pendulum-v1 has no friction, so without the brake a light pendulum would spin at the
speed cap forever and keep spinning after the mass switches; with it each mass settles
into its own regime (the light one swings wide and fast, the heavy one barely answers).

gymnasium is an optional extra (``pip install -e '.[worlds]'``): it is imported when a
pendulum world is made, never by the rest of hsmc. The engine steps one sample at a time
(that is how it is driven); the policy, the switches and the noise are vectorized.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .switching import CommandWorld, SmoothPolicy, StickySwitch, gym_env

__all__ = ["PendulumConfig", "PendulumWorld", "make_env"]


@dataclass(frozen=True)
class PendulumConfig:
    """Parameters of the pendulum world: the masses (kg) the engine's ``m`` switches
    among, and the torque policy (N m; gymnasium clips torques to +-2)."""

    masses: tuple[float, ...] = (0.25, 1.0, 4.0)
    dwell: float = 1000.0  # mean steps between mass switches
    torque_sigma: float = 2.0  # stationary std of the torque commands before clipping
    torque_a: float = 0.9  # command correlation per step (time constant 10 steps)
    damping: float = 1.0  # the policy also brakes: torque -= damping * theta-dot
    sensor_noise: float = 0.01  # on each observation component

    def __post_init__(self) -> None:
        if len(self.masses) < 2 or not all(m > 0 for m in self.masses):
            raise ValueError(f"the pendulum needs >= 2 masses, all > 0, got {self.masses}")


def make_env() -> Any:
    """The unwrapped ``Pendulum-v1`` (``m``, ``l``, ``g`` change between steps)."""
    return gym_env("Pendulum-v1", "pendulum")


@dataclass
class PendulumWorld(CommandWorld):
    """A seeded, chunk-invariant stream of pendulum steps: motor (n, 1) torque, sensor
    (n, 3) observation, config = the mass index (``d`` holds the mass)."""

    config: PendulumConfig = field(default_factory=PendulumConfig)
    seed: int = 0
    # theta-dot (channel 2) is the rate a torque acts on: its change is the angular
    # acceleration, 3 g / (2 l) sin(theta) + 3 / (m l^2) u, the law that holds the mass
    change_channels = (2,)

    def __post_init__(self) -> None:
        cfg = self.config
        s_switch, s_policy, s_sensor, s_init = np.random.SeedSequence(self.seed).spawn(4)
        self._switch = StickySwitch(len(cfg.masses), cfg.dwell, s_switch)
        self._policy = SmoothPolicy(1, cfg.torque_sigma, cfg.torque_a, s_policy)
        self._rng_sensor = np.random.default_rng(s_sensor)
        self._env = make_env()
        self._env.reset(seed=int(np.random.default_rng(s_init).integers(2**31)))
        self._dt = float(self._env.dt)

    def _advance(self, n, label, switched):
        cfg = self.config
        env = self._env
        babble = self._policy.step(n)[:, 0]
        mass = np.asarray(cfg.masses, dtype=float)[label]
        obs = np.empty((n, 3))
        torque = np.empty((n, 1))
        lim = float(env.max_torque)
        for i in range(n):  # the engine itself is sequential (and the brake is feedback)
            env.m = float(mass[i])
            u = min(max(babble[i] - cfg.damping * float(env.state[1]), -lim), lim)
            torque[i, 0] = u
            obs[i] = env.step(torque[i])[0]
        sensor = obs + self._rng_sensor.normal(0.0, cfg.sensor_noise, (n, 3))
        return torque, sensor, mass
