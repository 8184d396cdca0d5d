"""The small interface every sink implements. The service calls these in stream order,
from one thread; a sink never calls back into the learner."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    from ..core.learner import Estimate, Learner
    from ..types import SampleBatch, TruthBatch

__all__ = ["Sink", "NullSink"]


class Sink(Protocol):
    def on_samples(self, agent: str, batch: SampleBatch, payload: bytes, encoding: str) -> None:
        """A valid input batch, with its original payload and zenoh encoding string."""

    def on_truth(self, agent: str, truth: TruthBatch, payload: bytes, encoding: str) -> None:
        """Ground truth from a simulator (when the source carries it)."""

    def on_estimates(
        self, agent: str, batch: SampleBatch, est: Estimate, payload: bytes, encoding: str
    ) -> None:
        """The estimates for ``batch`` and their encoded payload as published."""

    def on_event(self, agent: str, event: dict[str, Any]) -> None:
        """A learner or service event (re-clustering, new/retired context, dropped input)."""

    def on_recluster(self, agent: str, learner: Learner) -> None:
        """Called right after a new partition took effect; ``learner.inspect()`` has the
        prototypes, spectral embedding and windowed transition matrix."""

    def close(self) -> None:
        """Flush and finish. Called exactly once, also on SIGINT/SIGTERM."""


class NullSink:
    """A sink that writes nothing."""

    def on_samples(self, agent, batch, payload, encoding) -> None:  # noqa: D102
        pass

    def on_truth(self, agent, truth, payload, encoding) -> None:  # noqa: D102
        pass

    def on_estimates(self, agent, batch, est, payload, encoding) -> None:  # noqa: D102
        pass

    def on_event(self, agent, event) -> None:  # noqa: D102
        pass

    def on_recluster(self, agent, learner) -> None:  # noqa: D102
        pass

    def close(self) -> None:  # noqa: D102
        pass
