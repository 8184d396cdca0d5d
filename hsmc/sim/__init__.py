"""Simulated worlds that stream sensorimotor samples with their ground truth: the wall
world of the paper and four command-driven worlds (arm, rooms, pendulum, car). Pure and
seeded: no zenoh, files or clocks. ``make_world(name, seed)`` gets any of them by name."""

from .arm import ArmConfig, ArmWorld
from .car import CarConfig, CarWorld
from .pendulum import PendulumConfig, PendulumWorld
from .rooms import RoomsConfig, RoomsWorld
from .wall import PRESETS, Chunk, WallWorld, WorldConfig, preset
from .worlds import WORLDS, make_world, world_names

__all__ = ["WallWorld", "WorldConfig", "Chunk", "PRESETS", "preset", "ArmWorld", "ArmConfig",
           "RoomsWorld", "RoomsConfig", "PendulumWorld", "PendulumConfig", "CarWorld", "CarConfig",
           "WORLDS",
           "make_world", "world_names"]
