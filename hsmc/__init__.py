"""hsmc: a hierarchical online learner of sensorimotor contingencies."""

__version__ = "0.1.0"

from .core.learner import Estimate, Learner, LearnerConfig  # noqa: E402

__all__ = ["Learner", "LearnerConfig", "Estimate", "__version__"]
