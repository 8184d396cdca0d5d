"""hsmc: a hierarchical online learner of sensorimotor contingencies."""

__version__ = "0.1.0"

from .core.config import LearnerConfig  # noqa: E402
from .core.estimate import Estimate  # noqa: E402
from .core.learner import InlineExecutor, Learner  # noqa: E402

__all__ = ["Learner", "LearnerConfig", "Estimate", "InlineExecutor", "__version__"]
