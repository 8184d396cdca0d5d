"""Service benchmark: ``python -m benchmarks.service`` (``make bench``).

1. Throughput: the same samples learned in-process with ``learn_many`` (batches of 100) and
   end to end through ``hsmc learn`` (publisher process -> learner process -> estimates back
   to this process, protobuf, batches of 100). Reported as samples/s and their ratio, both
   measured in this one run so machine load affects both alike.
2. Latency: single samples published at 1 kHz from this process, sample -> estimate latency
   (p50, p99, max) over a window that contains re-clusterings.
3. Fleet: 100 agents at 100 Hz each in one learner process, p99 latency and RSS per agent
   (:mod:`benchmarks.fleet`; ``--fleet-agents 0`` skips it).

Run on an otherwise idle machine; the numbers are reported, not asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from typing import Any

import numpy as np

from hsmc.events import RECLUSTER
from hsmc.service import loopback

ENV = {**os.environ, "RERUN_ANALYTICS": "0"}


def _hsmc(*args: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "hsmc", *args],
        env=ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def _wait_learner(session: Any, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if any(r.ok for r in session.liveliness().get("hsmc/_alive/learner/*", timeout=1.0)):
            time.sleep(0.3)
            return
        time.sleep(0.1)
    raise RuntimeError("learner did not come up")


def _set_flags(items: list[str]) -> list[str]:
    flags = [f for item in items for f in ("--set", item)]
    return flags + ["--recluster", RECLUSTER_MODE[0], "--recluster-workers", str(WORKERS[0]),
                    "--job-threads", str(JOB_THREADS[0])]


RECLUSTER_MODE = ["thread"]  # the service's --recluster choice for this run
WORKERS = [1]  # the service's --recluster-workers for this run
JOB_THREADS = [2]  # the service's --job-threads for this run


def inprocess_rate(scenario: str, seed: int, steps: int, batch: int, sets: list[str] = ()) -> float:
    """learn_many samples/s on the stream the simulator publishes (same config as the
    service: background re-clustering)."""
    from hsmc import Learner, LearnerConfig
    from hsmc.service.common import LearnerPool
    from hsmc.sim import WallWorld, preset

    c = WallWorld(preset(scenario), seed=seed).step(steps)
    pool = LearnerPool(None, recluster=RECLUSTER_MODE[0], workers=WORKERS[0],  # the service's
                       job_threads=JOB_THREADS[0])
    try:
        learner = Learner(LearnerConfig.from_items(list(sets)), executor=pool.executor,
                          job_map=pool.job_map)
        done = []
        for i in range(0, steps, batch):
            learner.learn_many(c.motor[i : i + batch], c.sensor[i : i + batch])
            done.append(time.perf_counter())
    finally:
        pool.close()
    # first batch to last, as measured end to end (excludes process start-up)
    return (steps - batch) / (done[-1] - done[0])


WARM = 5000  # samples of a separate warm-up agent, so first-use costs stay out of the window


def _warm_up(session: Any, ep: str, scenario: str) -> None:
    """Run a short stream on agent ``warm`` through the fresh learner process and wait for
    its estimates: imports, BLAS start-up and the first re-clustering happen here."""
    got = []
    with session.declare_subscriber("hsmc/warm/estimates", lambda s: got.append(1)):
        sim = _hsmc("sim", "-e", ep, "--no-multicast-scouting", "--agent", "warm",
                    "--scenario", scenario, "--steps", str(WARM), "--batch", "100",
                    "--max-rate", "--no-truth", "--seed", "99")
        deadline = time.monotonic() + 120
        while len(got) < WARM // 100 and time.monotonic() < deadline:
            time.sleep(0.01)
        sim.wait(timeout=30)


def end_to_end_rate(
    scenario: str, seed: int, steps: int, batch: int, sets: list[str] = ()
) -> float:
    """Samples/s from the first to the last estimate message seen by this process."""
    from hsmc import wire

    ep = loopback.endpoint(loopback.free_port())
    flags = ["--no-multicast-scouting"]
    learner = _hsmc(
        "learn", "-l", ep, *flags, "--max-samples", str(steps + WARM), *_set_flags(sets)
    )
    sim = None
    times: list[float] = []
    counts: list[int] = []
    try:
        with loopback.session(connect=ep) as s:
            done = threading.Event()

            def on_est(sample: Any) -> None:
                times.append(time.perf_counter())
                payload = sample.payload.to_bytes()
                counts.append(len(wire.decode_estimates(payload, str(sample.encoding))["seq"]))
                if sum(counts) >= steps:
                    done.set()

            with s.declare_subscriber("hsmc/bench/estimates", on_est):
                _wait_learner(s)
                _warm_up(s, ep, scenario)
                sim = _hsmc("sim", "-e", ep, *flags, "--agent", "bench", "--scenario", scenario,
                            "--seed", str(seed), "--steps", str(steps), "--batch", str(batch),
                            "--max-rate", "--no-truth")
                done.wait(timeout=600)
    finally:
        for p in (sim, learner):
            if p is not None:
                try:
                    p.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    p.kill()
    if sum(counts) < steps or len(times) < 2:
        raise RuntimeError(f"only {sum(counts)} of {steps} estimates arrived")
    return (steps - counts[0]) / (times[-1] - times[0])


def latency(
    scenario: str,
    seed: int,
    steps: int,
    rate: float,
    sets: list[str] = (),
    warm_until: int = 2000,
) -> dict[str, Any]:
    """Single-sample publishing at ``rate`` Hz; latency = estimate arrival - publish time."""
    import zenoh

    from hsmc import wire
    from hsmc.sim import WallWorld, preset
    from hsmc.types import SampleBatch

    c = WallWorld(preset(scenario), seed=seed).step(steps)
    ep = loopback.endpoint(loopback.free_port())
    learner = _hsmc("learn", "-l", ep, "--no-multicast-scouting", "--max-samples",
                    str(steps + WARM), *_set_flags(sets))
    sent = np.full(steps, np.nan)
    recv: list[tuple[float, bytes, str]] = []
    events: list[bytes] = []
    try:
        with loopback.session(connect=ep) as s:
            done = threading.Event()

            def on_est(sample: Any) -> None:
                recv.append((time.perf_counter(), sample.payload.to_bytes(), str(sample.encoding)))
                if len(recv) >= steps:
                    done.set()

            with (
                s.declare_subscriber("hsmc/lat/estimates", on_est),
                s.declare_subscriber(
                    "hsmc/lat/events", lambda x: events.append(x.payload.to_bytes())
                ),
            ):
                _wait_learner(s)
                _warm_up(s, ep, scenario)
                pub = s.declare_publisher(
                    "hsmc/lat/samples",
                    encoding=wire.SAMPLES_PROTOBUF,
                    congestion_control=zenoh.CongestionControl.BLOCK,
                )
                msgs = [
                    wire.encode_samples(
                        SampleBatch(
                            c.seq[i : i + 1],
                            c.t[i : i + 1],
                            c.motor[i : i + 1],
                            c.sensor[i : i + 1],
                        )
                    )
                    for i in range(steps)
                ]
                t0 = time.perf_counter()
                for i in range(steps):
                    delay = t0 + i / rate - time.perf_counter()
                    if delay > 0:
                        time.sleep(delay)
                    sent[i] = time.perf_counter()
                    pub.put(msgs[i])
                done.wait(timeout=60)
                pub.undeclare()
    finally:
        try:
            learner.wait(timeout=30)
        except subprocess.TimeoutExpired:
            learner.kill()
    lat = np.full(steps, np.nan)
    for t, payload, enc in recv:
        for q in wire.decode_estimates(payload, enc)["seq"].tolist():
            lat[q] = t - sent[q]
    ms = lat * 1e3
    evs = [json.loads(e) for e in events]
    rec = [e.get("sample") for e in evs if e.get("kind") == RECLUSTER]
    after = ms[warm_until:]  # past the warm-up (prototype initialisation, first imports)
    return {
        "n": int(np.isfinite(ms).sum()),
        "p50_ms": float(np.nanpercentile(ms, 50)),
        "p99_ms": float(np.nanpercentile(ms, 99)),
        "max_ms": float(np.nanmax(ms)),
        "max_at": int(np.nanargmax(ms)),
        "p50_after_ms": float(np.nanpercentile(after, 50)),
        "p99_after_ms": float(np.nanpercentile(after, 99)),
        "max_after_ms": float(np.nanmax(after)),
        "reclusterings": rec,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.service", description=__doc__)
    p.add_argument("--scenario", default="translate5")
    p.add_argument("--steps", type=int, default=40_000, help="throughput run length")
    p.add_argument("--latency-steps", type=int, default=12_000, help="1 kHz run length")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="LearnerConfig override, applied to every run",
    )
    p.add_argument("--recluster", choices=["thread", "process"], default="thread")
    p.add_argument("--recluster-workers", type=int, default=1, metavar="N",
                   help="the service's re-clustering workers (shared by its agents)")
    p.add_argument("--job-threads", type=int, default=2, metavar="N",
                   help="the service's --job-threads (a job's candidates scored at once)")
    p.add_argument("--repeats", type=int, default=2, help="throughput runs (best is kept)")
    p.add_argument("--fleet-agents", type=int, default=100, help="0: no fleet row")
    p.add_argument("--fleet-rate", type=float, default=100.0, help="Hz per agent")
    p.add_argument("--fleet-seconds", type=float, default=30.0)
    a = p.parse_args(argv)
    RECLUSTER_MODE[0] = a.recluster
    WORKERS[0] = a.recluster_workers
    JOB_THREADS[0] = a.job_threads
    if a.sets:
        print("learner overrides:", " ".join(a.sets))
    inprocess_rate(a.scenario, a.seed + 1, 5000, 100, a.sets)  # warm imports and caches
    inproc = e2e = 0.0
    for _ in range(a.repeats):  # interleaved, best of each: the machine is shared
        inproc = max(inproc, inprocess_rate(a.scenario, a.seed, a.steps, 100, a.sets))
        e2e = max(e2e, end_to_end_rate(a.scenario, a.seed, a.steps, 100, a.sets))
    print(f"throughput ({a.steps} samples, batches of 100, protobuf, best of {a.repeats}):")
    print(f"  in-process learn_many  {inproc:12,.0f} samples/s")
    print(f"  end to end hsmc learn  {e2e:12,.0f} samples/s   ratio {e2e / inproc:.2f}")
    lat = latency(a.scenario, a.seed, a.latency_steps, 1000.0, a.sets)
    print(
        f"latency at 1 kHz, single samples ({lat['n']} samples; re-clusterings took effect "
        f"at samples {lat['reclusterings']}):"
    )
    print(
        f"  whole run         p50 {lat['p50_ms']:.2f} ms  p99 {lat['p99_ms']:.2f} ms  "
        f"max {lat['max_ms']:.1f} ms (sample {lat['max_at']})"
    )
    print(
        f"  after sample 2000 p50 {lat['p50_after_ms']:.2f} ms  p99 {lat['p99_after_ms']:.2f}"
        f" ms  max {lat['max_after_ms']:.1f} ms   (target p99 <= 5 ms)"
    )
    print(f"  targets: end to end >= 200 000 samples/s and >= 0.8 x in-process: "
          f"{'met' if e2e >= 200_000 and e2e >= 0.8 * inproc else 'MISSED'}; "
          f"p99 <= 5 ms: {'met' if lat['p99_after_ms'] <= 5.0 else 'MISSED'}")
    if a.fleet_agents > 0:
        from .fleet import describe, fleet

        r = fleet(a.fleet_agents, a.fleet_rate, a.fleet_seconds, a.scenario, a.sets,
                  RECLUSTER_MODE[0], workers=WORKERS[0], job_threads=JOB_THREADS[0])
        print(describe(r))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
