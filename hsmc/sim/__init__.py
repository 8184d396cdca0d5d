"""Simulated worlds that stream sensorimotor samples with their ground truth (the wall
world of the paper today). Pure and seeded: no zenoh, files or clocks."""

from .wall import PRESETS, Chunk, WallWorld, WorldConfig, preset

__all__ = ["WallWorld", "WorldConfig", "Chunk", "PRESETS", "preset"]
