"""Memory stays bounded in an open world: ``python -m benchmarks.memory``.

Feeds translate5-return (walls that leave and come back) looped, in batches of 100, and
prints the resident set size (VmRSS) at checkpoints; the learner's window, context memory
and id tables are all bounded, so RSS should be flat after the first window. The same run
gives the amortized rate over the first ``--rate-at`` samples (re-clusterings inline, one
BLAS thread), with its re-clustering jobs' share of that time
(:mod:`benchmarks.job_clock`): ``benchmarks.library --long`` runs it in a fresh process
for both rows.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from threadpoolctl import threadpool_limits

from hsmc import Learner
from hsmc.sim import WallWorld, preset

from .job_clock import JobClock, job_bound

__all__ = ["rss_mib", "main"]

RATE_TARGET = 300_000  # samples/s, issue 10's row over 1 000 000 samples


def rss_mib() -> float:
    """Resident set size of this process, MiB (Linux /proc)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=2_000_000)
    p.add_argument("--every", type=int, default=200_000)
    p.add_argument("--rate-at", type=int, default=1_000_000,
                   help="report the amortized rate over this many samples")
    args = p.parse_args(argv)
    chunk = WallWorld(preset("translate5-return"), seed=0).step(120000)
    with threadpool_limits(1):
        return _run(args, chunk)


def _run(args: argparse.Namespace, chunk) -> int:
    clock = JobClock()
    lr = Learner(executor=clock)
    out = []
    n = 0
    rate = bound = None
    t0 = time.perf_counter()
    while n < args.samples:
        for i in range(0, len(chunk), 100):
            lr.learn_many(chunk.motor[i : i + 100], chunk.sensor[i : i + 100])
            lr.pop_events()
            n += 100
            if n == args.rate_at:
                wall = time.perf_counter() - t0
                rate, bound = n / wall, job_bound(n, wall, clock, RATE_TARGET)
            if n % args.every == 0:
                out.append({"samples": n, "rss_mib": round(rss_mib(), 1),
                            "remembered": len(lr.memory.ids)})
                print(json.dumps(out[-1]), file=sys.stderr, flush=True)
            if n >= args.samples:
                break
    first, last = out[0]["rss_mib"], out[-1]["rss_mib"]
    print(json.dumps({"checkpoints": out, "amortized_samples_per_s": rate, "job_bound": bound,
                      "rate_at": args.rate_at, "growth": round(last / first - 1.0, 4),
                      "max_over_first": round(max(o["rss_mib"] for o in out) / first - 1, 4),
                      "mean_abs_dev": float(np.mean([abs(o["rss_mib"] - first) for o in out]))}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
