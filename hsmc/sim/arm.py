"""A planar 2-link arm that babbles with joint velocity commands and feels an object only
where its hand touches it.

The context is *which of three object placements is active*. The joint angles respond to
the commands the same way in every context, so the contexts share all their states except
the few where the hand is inside the active placement and the contact flag is 1. A
learner has to keep that evidence between touches (hundreds of steps apart), which is what
makes the world aliased and hard. The motor is a command (``motor_kind = "command"``): the
sensor state follows from the state and the command, not from the command alone.

Vectorized: the joint angles are a reflected free walk of the executed velocities (one
cumsum a chunk), the contact a distance test of the forward kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .switching import CommandWorld, SmoothPolicy, StickySwitch, fold

__all__ = ["ArmConfig", "ArmWorld", "hand_position"]


@dataclass(frozen=True)
class ArmConfig:
    """Parameters of the arm world (lengths in metres, angles in radians, dt in seconds).
    ``placements`` are hand-space disc centres; ``radius`` their size."""

    links: tuple[float, float] = (1.0, 0.8)
    q_low: tuple[float, float] = (-1.2, 0.3)
    q_high: tuple[float, float] = (1.2, 2.6)
    placements: tuple[tuple[float, float], ...] = ((1.3, -0.6), (0.6, 1.05), (1.55, 0.35))
    radius: float = 0.4
    dwell: float = 1000.0  # mean steps between placement switches
    command_sigma: float = 3.0  # stationary std of the velocity commands, rad/s
    command_a: float = 0.8  # command correlation per step (time constant 5 steps)
    motor_noise: float = 0.2  # executed velocity = command + this noise, rad/s
    sensor_noise: float = 0.005  # on the measured joint angles, rad
    dt: float = 0.05

    def __post_init__(self) -> None:
        if len(self.placements) < 2:
            raise ValueError("the arm world needs at least 2 placements")
        if not all(h > lo for lo, h in zip(self.q_low, self.q_high, strict=True)):
            raise ValueError("q_high must exceed q_low for both joints")
        if not self.radius > 0 or not self.dt > 0:
            raise ValueError("radius and dt must be > 0")


def hand_position(q: np.ndarray, links: tuple[float, float]) -> np.ndarray:
    """(n, 2) hand position of joint angles q (n, 2): the forward kinematics."""
    l1, l2 = links
    a, b = q[:, 0], q[:, 0] + q[:, 1]
    return np.column_stack([l1 * np.cos(a) + l2 * np.cos(b), l1 * np.sin(a) + l2 * np.sin(b)])


@dataclass
class ArmWorld(CommandWorld):
    """A seeded, chunk-invariant stream of arm steps: motor (n, 2) joint velocity commands,
    sensor (n, 3) = joint angles + contact flag, config = the active placement."""

    config: ArmConfig = field(default_factory=ArmConfig)
    seed: int = 0

    def __post_init__(self) -> None:
        cfg = self.config
        s_switch, s_policy, s_motor, s_sensor, s_init = np.random.SeedSequence(self.seed).spawn(5)
        self._switch = StickySwitch(len(cfg.placements), cfg.dwell, s_switch)
        self._policy = SmoothPolicy(2, cfg.command_sigma, cfg.command_a, s_policy)
        self._rng_motor = np.random.default_rng(s_motor)
        self._rng_sensor = np.random.default_rng(s_sensor)
        self._free = np.random.default_rng(s_init).uniform(cfg.q_low, cfg.q_high)
        self._dt = cfg.dt

    def _advance(self, n, label, switched):
        cfg = self.config
        u = self._policy.step(n)
        vel = u + self._rng_motor.normal(0.0, cfg.motor_noise, (n, 2))
        free = self._free + np.cumsum(vel * cfg.dt, axis=0)
        if n:
            self._free = free[-1].copy()
        q = fold(free, np.asarray(cfg.q_low), np.asarray(cfg.q_high))
        centres = np.asarray(cfg.placements, dtype=float)
        hand = hand_position(q, cfg.links)
        contact = np.linalg.norm(hand - centres[label], axis=1) < cfg.radius
        angles = q + self._rng_sensor.normal(0.0, cfg.sensor_noise, (n, 2))
        sensor = np.column_stack([angles, contact.astype(float)])
        return u, sensor, np.linalg.norm(centres, axis=1)[label]
