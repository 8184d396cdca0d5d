"""What bounds an amortized rate: the re-clustering jobs' own time inside a run.

A job takes effect at a fixed transition count, and each job starts from the partition
the one before it produced, so the jobs of a run are one chain: no executor, thread or
apply delay hides them, and a run takes at least their sum. ``JobClock`` is the
learner's inline executor with a stopwatch; :func:`job_bound` turns a run's wall time and
its jobs' time into the rows that say how far a target is from the jobs alone.
"""

from __future__ import annotations

import inspect
import time
from collections import Counter
from dataclasses import dataclass, field

from hsmc.core.learner import InlineExecutor

__all__ = ["JobClock", "job_bound"]


def _kind(fn, args: tuple, kw: dict) -> str:
    """The job's kind, from the arguments ``Learner._submit`` gives ``fn`` (``recluster``),
    bound to its signature by name."""
    given = inspect.signature(fn).bind(*args, **kw).arguments
    if given.get("steady"):
        return "steady"
    if given.get("recent") is not None:
        return "change"
    if given.get("narrow"):
        return "narrow"
    return "cold" if given.get("k_hint") is None else "full"


@dataclass
class JobClock(InlineExecutor):
    """Runs each job at submission, as the default executor does, and keeps its seconds."""

    seconds: list[float] = field(default_factory=list)
    kinds: list[str] = field(default_factory=list)

    def submit(self, fn, *args, **kw):
        t0 = time.perf_counter()
        done = super().submit(fn, *args, **kw)
        self.seconds.append(time.perf_counter() - t0)
        self.kinds.append(_kind(fn, args, kw))
        return done

    def summary(self) -> str:
        """``5 jobs: 1 cold, 2 full, 1 narrow, 1 steady``, in the order kinds first ran."""
        counts = Counter(self.kinds)
        return f"{len(self.kinds)} jobs: " + ", ".join(f"{n} {k}" for k, n in counts.items())


def job_bound(steps: int, wall: float, jobs: JobClock, target: float) -> dict:
    """Rows of a run of ``steps`` samples in ``wall`` seconds: its jobs' share of the time,
    the rate with the jobs free, and the mean seconds a job may take for the run to reach
    ``target`` samples/s with the rest of the run as it is (negative: the rest alone is
    too slow)."""
    job_s = float(sum(jobs.seconds))
    rest = max(wall - job_s, 1e-9)
    n = max(len(jobs.seconds), 1)
    return {"jobs": len(jobs.seconds), "job_kinds": jobs.summary(), "job_s": job_s,
            "job_share": job_s / wall if wall > 0 else 0.0,
            "without_jobs_samples_per_s": steps / rest,
            "job_budget_s": (steps / target - rest) / n}
