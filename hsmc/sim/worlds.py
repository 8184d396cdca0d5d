"""Every simulated world by name: the wall presets of the paper and the command-driven
worlds (arm, rooms, pendulum, car). ``make_world(name, seed)`` is what ``hsmc sim`` and
``hsmc eval`` call; every world has ``step(n) -> Chunk``, ``n_contexts`` and
``motor_kind`` ("position": the sensor is a function of the motor, as at the wall;
"command": the motor is a velocity or torque, and a context is a law of how the sensors
follow from state and command)."""

from __future__ import annotations

from dataclasses import fields, replace
from typing import Any, Protocol

from .arm import ArmConfig, ArmWorld
from .car import CarConfig, CarWorld
from .pendulum import PendulumConfig, PendulumWorld
from .rooms import RoomsConfig, RoomsWorld
from .wall import PRESETS, Chunk, WallWorld, preset

__all__ = ["World", "WORLDS", "world_names", "make_world", "is_wall"]


class World(Protocol):
    motor_kind: str
    change_channels: tuple[int, ...]  # sensor channels whose change the learner is told of

    @property
    def n_contexts(self) -> int: ...

    def step(self, n: int) -> Chunk: ...


# name -> (world class, its config class); the pendulum imports gymnasium only when made
WORLDS: dict[str, tuple[type, type]] = {
    "arm": (ArmWorld, ArmConfig),
    "car": (CarWorld, CarConfig),
    "rooms": (RoomsWorld, RoomsConfig),
    "pendulum": (PendulumWorld, PendulumConfig),
}


def world_names() -> list[str]:
    """The wall presets, then the command-driven worlds."""
    return sorted(PRESETS) + sorted(WORLDS)


def is_wall(name: str) -> bool:
    return name in PRESETS


def make_world(name: str, seed: int = 0, **overrides: Any) -> World:
    """The named world, seeded, with any field of its config overridden (a wall preset's
    ``sigma_m``/``phases``, an arm's ``dwell``...). Unknown names or fields raise
    ``ValueError`` naming what is accepted."""
    if is_wall(name):
        return WallWorld(preset(name, **overrides), seed=seed)
    if name not in WORLDS:
        raise ValueError(f"unknown world {name!r}; choose from {world_names()}")
    cls, cfg_cls = WORLDS[name]
    known = {f.name for f in fields(cfg_cls)}
    bad = sorted(set(overrides) - known)
    if bad:
        raise ValueError(f"the {name} world has no parameter {bad[0]!r}; it has {sorted(known)}")
    return cls(replace(cfg_cls(), **overrides), seed=seed)
