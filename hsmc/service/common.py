"""Pieces shared by ``hsmc learn`` and ``hsmc demo``: learner options, learner creation, and
the rerun / MCAP sinks a run asks for."""

from __future__ import annotations

import argparse
import logging
import os
import textwrap
import uuid
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from typing import Any

from ..core.learner import Learner

__all__ = [
    "add_learner_args",
    "learner_config",
    "LearnerPool",
    "build_sinks",
]

log = logging.getLogger(__name__)


def add_learner_args(parser: argparse.ArgumentParser) -> None:
    """``--set FIELD=VALUE`` and ``--recluster``; the learner fields (name, default,
    meaning) are listed at the end of ``--help``."""
    from ..core.config import describe_fields

    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.description = textwrap.fill(parser.description or "", 88)
    parser.epilog = "learner fields (--set FIELD=VALUE; name, default, meaning):\n" + \
        describe_fields()
    g = parser.add_argument_group("learner")
    g.add_argument(
        "--set",
        dest="learner_set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="set a learner field (listed below; VALUE parsed as JSON when possible, "
        "e.g. k=5, k=null, parsimony=true), repeatable",
    )
    g.add_argument(
        "--recluster",
        choices=["thread", "process", "inline"],
        default="thread",
        help="where re-clustering runs: a background thread (default), a background process "
        "(no GIL contention, but results cross a process boundary; may help with more cores) "
        "or inline. Estimates are identical.",
    )
    g.add_argument(
        "--recluster-workers",
        type=int,
        default=1,
        metavar="N",
        help="re-clustering jobs run at once, shared by all agents (threads or processes; "
        "default 1). Estimates are identical.",
    )
    g.add_argument(
        "--job-threads",
        type=int,
        default=2,
        metavar="N",
        help="threads that score one job's candidate partitions at once (its kernels "
        "release the GIL), shared by all agents; 1 scores them in the job's own thread "
        "(default 2; with --recluster process, 1). Estimates are identical.",
    )


def learner_config(items: list[str]) -> Any:
    """A ``LearnerConfig`` from ``--set FIELD=VALUE`` strings (see
    :func:`hsmc.core.config.config_from_options`)."""
    from ..core.config import config_from_options

    return config_from_options(items)


def _worker_init() -> None:
    """Re-clustering worker process: leave SIGINT/SIGTERM to the service, which shuts the
    pool down itself (a Ctrl-C reaching the worker would break the pending job); run at
    the lowest CPU priority so the receive path keeps its core; import (and compile) the
    job's code now rather than when the first re-clustering is due."""
    import os
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        os.nice(19)
    except OSError:
        pass
    from ..core import contexts, recluster  # noqa: F401

    contexts.load_kernels()


def _warm(_: int = 0) -> int:
    return os.getpid()


def _score_thread_init() -> None:
    """A thread scoring a job's candidates runs at a lower CPU priority than the receive
    path (Linux: the nice value is per thread), so a job using every core still leaves
    the samples their turn. The job's own thread is not lowered: it is the job's
    critical path, and a job that finishes later stalls the stream at its deadline
    (niced too, the 1 kHz p99 after sample 2 000 read 138-227 ms against 12-140 ms,
    README, Speed)."""
    import threading

    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 10)
    except (AttributeError, OSError):
        pass


class LearnerPool:
    """Creates and loads learners sharing one background re-clustering executor.

    The library makes re-clusterings take effect at a deterministic transition count, so
    using the executor changes speed, never estimates.
    """

    def __init__(self, config: Any, recluster: str = "thread", workers: int = 1,
                 job_threads: int = 1) -> None:
        for flag, n in (("--recluster-workers", workers), ("--job-threads", job_threads)):
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise ValueError(f"{flag} must be an integer >= 1, got {n!r}")
        self.config = config
        self.executor: Any = None
        self.scorer: ThreadPoolExecutor | None = None  # a job's candidates, in parallel
        if job_threads > 1 and recluster != "process":  # (a pool's map cannot be pickled)
            self.scorer = ThreadPoolExecutor(job_threads, thread_name_prefix="recluster-score",
                                             initializer=_score_thread_init)
        self.job_map = self.scorer.map if self.scorer is not None else None
        if recluster == "thread":
            import sys

            self.executor = ThreadPoolExecutor(workers, thread_name_prefix="recluster")
            # A re-clustering thread keeps the GIL for up to the switch interval (5 ms by
            # default) each time it gets it; a short interval bounds the wait of the
            # receive path to a fraction of a millisecond at a small cost to the job.
            sys.setswitchinterval(min(sys.getswitchinterval(), 2e-4))
        elif recluster == "process":
            import multiprocessing

            # forkserver: never fork a process holding zenoh's runtime threads
            ctx = multiprocessing.get_context("forkserver")
            self.executor = ProcessPoolExecutor(workers, mp_context=ctx,
                                                initializer=_worker_init)
            self.executor.submit(_warm).result(timeout=120)  # start it before any sample

    def new(self, agent: str = "") -> Learner:
        return Learner(self.config, executor=self.executor, job_map=self.job_map)

    def load(self, path: str) -> Learner:
        # a pending re-clustering is re-submitted on load: it runs on our executor
        return Learner.load(path, executor=self.executor, job_map=self.job_map)

    def close(self) -> None:
        if self.executor is not None:
            self.executor.shutdown(wait=True, cancel_futures=True)
        if self.scorer is not None:  # after the jobs: a running job still maps onto it
            self.scorer.shutdown(wait=True, cancel_futures=True)


def build_sinks(
    rrd: str | None,
    mcap: str | None,
    rerun_connect: str | None = None,
    metadata: dict[str, Any] | None = None,
    run_id: str | None = None,
) -> list[Any]:
    """The sinks requested by ``--rrd`` / ``--rerun-connect`` / ``--mcap``."""
    sinks: list[Any] = []
    run_id = run_id or uuid.uuid4().hex[:12]
    if rrd or rerun_connect:
        from ..sinks.rerun_sink import RerunSink  # imports rerun: only when asked for

        sinks.append(RerunSink(rrd, rerun_connect, app_id="hsmc", run_id=run_id))
    if mcap:
        from ..sinks.mcap_sink import McapSink

        sinks.append(McapSink(mcap, metadata={"run_id": run_id, **(metadata or {})}))
    return sinks
