"""Sinks: where a learner's inputs and outputs are written (rerun, MCAP, ...)."""

from .base import NullSink, Sink

__all__ = ["Sink", "NullSink"]
