"""hsmc: a hierarchical online learner of sensorimotor contingencies."""

__version__ = "0.1.0"

from .learner import Estimate, InlineExecutor, Learner, LearnerConfig  # noqa: E402

__all__ = ["Learner", "LearnerConfig", "Estimate", "InlineExecutor", "__version__"]
