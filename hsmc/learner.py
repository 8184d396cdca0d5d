"""The public :class:`Learner`: the pure core learner plus snapshot files.

File handling lives here, not in ``hsmc.core``, which stays free of I/O.
"""

from __future__ import annotations

import os

from .core import snapshot
from .core.config import LearnerConfig
from .core.learner import Estimate, InlineExecutor
from .core.learner import Learner as CoreLearner

__all__ = ["Learner", "LearnerConfig", "Estimate", "InlineExecutor"]


class Learner(CoreLearner):
    """Online, hierarchical learner of sensorimotor contexts.

    >>> learner = Learner()                      # documented defaults, k not given
    >>> est = learner.learn_many(motor, sensor)  # doctest: +SKIP
    """

    def snapshot(self) -> bytes:
        """The whole state as ``.npz`` bytes (no pickle)."""
        return snapshot.dumps(self)

    @classmethod
    def from_snapshot(cls, data: bytes, executor=None) -> Learner:
        return snapshot.loads(data, executor, cls)

    def save(self, path: str | os.PathLike) -> None:
        """Write the snapshot atomically (temp file, fsync, rename)."""
        data = self.snapshot()
        tmp = f"{os.fspath(path)}.tmp"
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: str | os.PathLike, executor=None) -> Learner:
        """A learner from a snapshot file; ValueError with the path if unreadable."""
        try:
            with open(path, "rb") as f:
                data = f.read()
        except OSError as exc:
            raise ValueError(f"cannot read snapshot {os.fspath(path)!r}: {exc}") from None
        try:
            return cls.from_snapshot(data, executor)
        except ValueError as exc:
            raise ValueError(f"{os.fspath(path)!r}: {exc}") from None
