"""The library's speed, as figures and ratios measured in one run:
``python -m benchmarks.library`` (``make bench`` adds ``--long``).

- ingestion between re-clusterings (default config, translate5, batches of 100), and the
  same one sample per call (the fixed cost of a call, which a fleet's messages pay);
- amortized over a whole 60 000-step run of translate-rotate-3x2 including all its
  re-clusterings (inline);
- one full re-clustering job on the default (30 000-transition) window, cold and warm,
  the narrow search a job is while the window grows and the partition holds, the
  steady re-fit a job is while the world does not change, and the job after a detected
  change; each the fastest of three runs of the same job;
- the same jobs and the amortized run with each job's candidates scored on two threads
  (``Learner(job_map=pool.map)``, the service's default ``--job-threads 2``), checked to
  give the same estimates;
- spectral partition of a planted 4 096-node graph vs default scikit-learn
  ``SpectralClustering(affinity="precomputed")`` on the same graph, with ARI;
- ``--long`` (about 1-2 minutes more): amortized over 1 000 000 samples and the resident set
  size from 200 000 to 2 000 000 samples, in a fresh process (``benchmarks.memory``).

Every run ends with the rows of issue 10's table and their targets.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from hsmc import Learner, LearnerConfig
from hsmc.core.recluster import recluster
from hsmc.core.spectral import spectral_partition
from hsmc.evaluation.metrics import adjusted_rand
from hsmc.sim import WallWorld, preset

from .job_clock import JobClock, job_bound

__all__ = ["run_bench", "main"]

JOB_THREADS = 2  # threads scoring one job's candidates in the threaded rows
AMORTIZED_TARGET = 200_000  # samples/s, issue 10's amortized row (60 000 steps)


def _planted(n_blocks: int, size: int, p_in: float, degree: int, seed: int):
    import scipy.sparse as sp

    rng = np.random.default_rng(seed)
    n = n_blocks * size
    truth = np.repeat(np.arange(n_blocks), size)
    src = np.repeat(np.arange(n), degree)
    inside = rng.random(len(src)) < p_in
    dst = np.where(inside, truth[src] * size + rng.integers(0, size, len(src)),
                   rng.integers(0, n, len(src)))
    return sp.csr_matrix((np.ones(len(src)), (src, dst)), shape=(n, n)), truth


JOB_REPEATS = 3
ONE_SAMPLE_CALLS = 10_000  # single-sample calls timed per pass


def _best(job) -> float:
    """Seconds of the fastest of ``JOB_REPEATS`` runs of ``job``."""
    times = []
    for _ in range(JOB_REPEATS):
        t0 = time.perf_counter()
        job()
        times.append(time.perf_counter() - t0)
    return min(times)


def _feed_timed(learner: Learner, chunk, start: int, stop: int,
                batch: int) -> tuple[float, float]:
    """Wall and process CPU seconds of feeding ``chunk[start:stop]`` in batches: on a
    shared machine the wall time moves with the other jobs' load (a run here read 335 000
    and 720 000 samples/s of the same code, 675 000 and 721 000 per CPU-second), the CPU
    time with the code."""
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(start, stop, batch):
        learner.learn_many(chunk.motor[i : i + batch], chunk.sensor[i : i + batch])
    return time.perf_counter() - t0, time.process_time() - c0


def _feed(learner: Learner, chunk, start: int, stop: int, batch: int) -> float:
    return _feed_timed(learner, chunk, start, stop, batch)[0]


def run_bench(steps: int = 60000, batch: int = 100, sklearn: bool = True,
              scenario: str = "translate-rotate-3x2") -> dict:
    from threadpoolctl import threadpool_limits

    out: dict = {}
    chunk = WallWorld(preset(scenario), seed=0).step(steps)

    def say(what: str) -> None:  # progress on stderr: the whole benchmark takes minutes
        print(f"benchmarks.library: {what}", file=sys.stderr, flush=True)

    with threadpool_limits(1):
        # load every compiled kernel first (numba's cache), as the service does at start:
        # a one-time cost that is not the rate
        warm = WallWorld(preset("translate5"), seed=1).step(3000)
        _feed(Learner(first_recluster=500), warm, 0, 3000, batch)
        # amortized: a whole run with its re-clusterings
        say(f"amortized run ({steps} steps of {scenario})")
        clock = JobClock()
        full = Learner(executor=clock)
        dt = _feed(full, chunk, 0, steps, batch)
        out["amortized_samples_per_s"] = steps / dt
        out["reclusterings"] = full.version
        out.update({f"amortized_{k}": v for k, v in
                    job_bound(steps, dt, clock, AMORTIZED_TARGET).items()})
        # the same run, each job's candidates scored on JOB_THREADS threads (the service's
        # default --job-threads): the same estimates, the job spread over the cores
        say(f"amortized run, candidates on {JOB_THREADS} threads")
        with ThreadPoolExecutor(JOB_THREADS) as pool:
            clock = JobClock()
            threaded = Learner(executor=clock, job_map=pool.map)
            dt = _feed(threaded, chunk, 0, steps, batch)
        out["amortized_threads_samples_per_s"] = steps / dt
        out["amortized_threads_job_share"] = job_bound(steps, dt, clock,
                                                       AMORTIZED_TARGET)["job_share"]
        out["threads_same_estimates"] = bool(
            np.array_equal(threaded.alpha, full.alpha)
            and np.array_equal(threaded.partition.labels, full.partition.labels))
        # one full re-clustering job on that run's window, as _trigger submits it: cold
        # (no partition yet) and warm (the partition in effect as the previous one)
        states = full.state_dict()["window.states"]  # the window, oldest first
        say("one re-clustering job, cold and warm")
        cfg = full.config
        nbrs = full.protos.neighbours(cfg.neighbours) if cfg.neighbours else None
        kw = {"motor": full.motor_coordinates()}  # the job's inputs, as the learner gives them
        prev = full.partition.models
        n = cfg.n_prototypes
        # each job timed JOB_REPEATS times, the best kept: one job is a fraction of a
        # second, and a shared machine stalls single runs by up to 2x
        out["recluster_job_s"] = _best(lambda: recluster(states, n, cfg, None, None, nbrs,
                                                         **kw))
        out["recluster_job_warm_s"] = _best(lambda: recluster(states, n, cfg, prev.n_contexts,
                                                              prev, nbrs, **kw))
        # the job of a growing window whose partition held: k searched around its k
        out["recluster_job_narrow_s"] = _best(lambda: recluster(
            states, n, cfg, prev.n_contexts, prev, nbrs, narrow=True, **kw))
        # the job of a world that has not changed: the contexts in effect re-fitted
        out["recluster_job_steady_s"] = _best(lambda: recluster(
            states, n, cfg, prev.n_contexts, prev, nbrs, steady=True, **kw))
        # the job after a detected change: fresh contexts for the last 1 500 transitions
        out["recluster_job_change_s"] = _best(lambda: recluster(
            states, n, cfg, prev.n_contexts, prev, nbrs, 1500, **kw))
        with ThreadPoolExecutor(JOB_THREADS) as pool:  # the same jobs, candidates threaded
            out["recluster_job_threads_s"] = _best(lambda: recluster(
                states, n, cfg, None, None, nbrs, pmap=pool.map, **kw))
            out["recluster_job_warm_threads_s"] = _best(lambda: recluster(
                states, n, cfg, prev.n_contexts, prev, nbrs, pmap=pool.map, **kw))
        out["recluster_window_transitions"] = int(len(states) - 1)
        # between re-clusterings: after the first partition, none due in the timed part;
        # best of three passes (the machine is shared: the best is the least disturbed)
        rates, cpu_rates = [], []
        chunk = WallWorld(preset("translate5"), seed=0).step(steps)
        say("ingestion between re-clusterings (3 passes)")
        for _ in range(3):
            lr = Learner(LearnerConfig(recluster_every=10**9))
            _feed(lr, chunk, 0, 20000, batch)
            wall, cpu = _feed_timed(lr, chunk, 20000, steps, batch)
            rates.append((steps - 20000) / wall)
            cpu_rates.append((steps - 20000) / cpu)
        out["ingest_samples_per_s"] = max(rates)
        out["ingest_samples_per_s_median"] = float(np.median(rates))
        out["ingest_cpu_samples_per_s"] = max(cpu_rates)
        # the same, one sample per call (a fleet's messages): the per-call fixed cost
        say("single-sample calls between re-clusterings (2 passes)")
        one = []
        for _ in range(2):
            lr = Learner(LearnerConfig(recluster_every=10**9))
            _feed(lr, chunk, 0, 20000, batch)
            one.append(ONE_SAMPLE_CALLS / _feed(lr, chunk, 20000, 20000 + ONE_SAMPLE_CALLS, 1))
        out["single_sample_calls_per_s"] = max(one)
        out["single_sample_call_us"] = 1e6 / max(one)
        # spectral step on a planted 4 096-node graph, k = 16
        say("spectral partition of a planted 4 096-node graph")
        g, truth = _planted(16, 256, 0.8, 10, 0)
        t0 = time.perf_counter()
        lab, _ = spectral_partition(g, 16, seed=0)
        out["spectral_4096_s"] = time.perf_counter() - t0
        out["spectral_4096_ari"] = adjusted_rand(truth, lab)
        if sklearn:
            from sklearn.cluster import SpectralClustering

            say("scikit-learn SpectralClustering on the same graph (slow)")
            a = (g + g.T).tocsr()
            t0 = time.perf_counter()
            sk = SpectralClustering(16, affinity="precomputed", random_state=0).fit_predict(a)
            out["sklearn_4096_s"] = time.perf_counter() - t0
            out["sklearn_4096_ari"] = adjusted_rand(truth, sk)
            out["spectral_speedup_vs_sklearn"] = out["sklearn_4096_s"] / out["spectral_4096_s"]
    return out


def run_long() -> dict:
    """Amortized over 1 000 000 samples and RSS 200 000 -> 2 000 000, in a fresh process."""
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "benchmarks.memory"], capture_output=True,
                         text=True, check=True)
    r = json.loads(res.stdout.strip().splitlines()[-1])
    pts = {c["samples"]: c["rss_mib"] for c in r["checkpoints"]}
    bound = r.get("job_bound") or {}
    return {"amortized_1m_samples_per_s": r["amortized_samples_per_s"],
            **{f"amortized_1m_{k}": v for k, v in bound.items()},
            "rss_200k_mib": pts.get(200_000), "rss_2m_mib": pts.get(2_000_000),
            "rss_growth": r["growth"], "rss_max_over_first": r["max_over_first"],
            "long_runtime_s": round(time.perf_counter() - t0, 1)}


ROWS = [  # issue 10's table: (what, key, unit, target test, target text)
    ("one re-clustering job, 30 000-transition window, warm: full search",
     "recluster_job_warm_s", "s", lambda v: v <= 0.03, "<= 0.03 s"),
    (f"  warm, candidates on {JOB_THREADS} threads", "recluster_job_warm_threads_s", "s",
     lambda v: v <= 0.03, "<= 0.03 s"),
    ("  warm: narrow search (the partition held, the window still growing)",
     "recluster_job_narrow_s", "s", lambda v: v <= 0.03, "<= 0.03 s"),
    ("  warm: steady re-fit (no change detected, the partition held)",
     "recluster_job_steady_s", "s", lambda v: v <= 0.03, "<= 0.03 s"),
    ("  warm: after a detected change (fresh contexts for its last 1 500 transitions)",
     "recluster_job_change_s", "s", lambda v: v <= 0.03, "<= 0.03 s"),
    ("same, cold", "recluster_job_s", "s", lambda v: v <= 0.1, "<= 0.1 s"),
    (f"  cold, candidates on {JOB_THREADS} threads", "recluster_job_threads_s", "s",
     lambda v: v <= 0.1, "<= 0.1 s"),
    ("learn_many amortized, 60 000 steps of 3x2, batches of 100", "amortized_samples_per_s",
     "/s", lambda v: v >= 200_000, ">= 200 000 /s"),
    ("  of it in its re-clustering jobs (a chain: each starts from the last)",
     "amortized_job_share", "%", None, "(no target: what bounds the row)"),
    ("  the same run with its jobs free (the rest of the run alone)",
     "amortized_without_jobs_samples_per_s", "/s", None, "(no target: the row's ceiling)"),
    ("  mean job time the target leaves (the rest of the run as it is)",
     "amortized_job_budget_s", "s", None, "(no target: against the job rows above)"),
    (f"  same, candidates on {JOB_THREADS} threads (same estimates)",
     "amortized_threads_samples_per_s", "/s", lambda v: v >= 200_000, ">= 200 000 /s"),
    ("learn_many amortized over 1 000 000 samples (translate5-return)",
     "amortized_1m_samples_per_s", "/s", lambda v: v >= 300_000, ">= 300 000 /s"),
    ("  of it in its re-clustering jobs", "amortized_1m_job_share", "%", None,
     "(no target: what bounds the row)"),
    ("  the same run with its jobs free", "amortized_1m_without_jobs_samples_per_s", "/s",
     None, "(no target: the row's ceiling)"),
    ("  mean job time the target leaves", "amortized_1m_job_budget_s", "s", None,
     "(no target: against the job rows above)"),
    ("between re-clusterings (translate5, best of 3)", "ingest_samples_per_s", "/s",
     lambda v: v >= 800_000, ">= 800 000 /s"),
    ("  the same per CPU-second of this process (the shared machine's load aside)",
     "ingest_cpu_samples_per_s", "/s", None, "(no target: the code's own speed)"),
    ("  one sample per call (the fleet row's messages, best of 2)",
     "single_sample_calls_per_s", "/s", None, "(no target: the per-call cost)"),
    ("RSS from 200 000 to 2 000 000 samples (growth)", "rss_growth", "",
     lambda v: abs(v) <= 0.10, "flat within 10 %"),
]


def table(res: dict) -> str:
    """The issue's rows with their targets (service rows: ``benchmarks.service``)."""
    lines = [f"{'what':66s} {'measured':>14s}  target"]
    for what, key, unit, ok, target in ROWS:
        v = res.get(key)
        if v is None:
            lines.append(f"{what:66s} {'(--long)':>14s}  {target}")
            continue
        shown = (f"{v:,.0f} {unit}" if unit == "/s" else f"{v:.1%}" if unit == "%"
                 else f"{v:.3f} {unit}" if unit else f"{v:+.1%}")
        verdict = "" if ok is None else ("  met" if ok(v) else "  MISSED")
        lines.append(f"{what:66s} {shown:>14s}  {target}{verdict}")
    for key, what in (("amortized_job_kinds", "  the 60 000-step run's"),
                      ("amortized_1m_job_kinds", "  the 1 000 000-sample run's")):
        if res.get(key):
            lines.append(f"{what:66s} {res[key]}")
    if res.get("rss_200k_mib") is not None:
        lines.append(f"{'  RSS at 200 000 / 2 000 000 samples':66s} "
                     f"{res['rss_200k_mib']:.0f} / {res['rss_2m_mib']:.0f} MiB")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.library", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=60000)
    p.add_argument("--batch", type=int, default=100)
    p.add_argument("--no-sklearn", action="store_true", help="skip the sklearn baseline")
    p.add_argument("--scenario", default="translate-rotate-3x2",
                   help="world of the amortized run and the re-clustering job")
    p.add_argument("--long", action="store_true",
                   help="also 1 000 000 samples amortized and RSS to 2 000 000 (1-2 min)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    res = run_bench(args.steps, args.batch, not args.no_sklearn, args.scenario)
    if args.long:
        res.update(run_long())
    if args.json:
        print(json.dumps(res))
    else:
        for k, v in res.items():
            print(f"{k:32s} {v:,.4g}" if isinstance(v, float) else f"{k:32s} {v}")
        print(table(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
