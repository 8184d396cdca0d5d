"""Measure what rerun logging costs the learner: ``python -m benchmarks.rerun_overhead``.

Runs the same simulated stream (batches of 100) through ``Learner.learn_many`` twice, once
alone and once feeding a :class:`~hsmc.sinks.rerun_sink.RerunSink` the way the service does
(truth, samples, estimates, events, re-clusterings). Reports wall time, process CPU time
(which includes rerun's own encoder threads, so nothing hides on the second core) and the CPU
time spent inside the sink calls.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from typing import Any

from hsmc.events import RECLUSTER


def _run(chunks: list[Any], sink: Any | None) -> dict[str, float]:
    """Wall time, process CPU time (all threads) and main-thread CPU spent inside sink calls."""
    from hsmc import Learner
    from hsmc.types import SampleBatch, TruthBatch

    learner = Learner()
    in_sink = 0.0
    w0, c0 = time.perf_counter(), time.process_time()
    for c in chunks:
        est = learner.learn_many(c.motor, c.sensor)
        events = learner.pop_events()
        if sink is None:
            continue
        s0 = time.thread_time()
        sb = SampleBatch(c.seq, c.t, c.motor, c.sensor)
        sink.on_truth("bench", TruthBatch(c.seq, c.config, c.d, c.phi), b"", "")
        sink.on_samples("bench", sb, b"", "")
        sink.on_estimates("bench", sb, est, b"", "")
        for ev in events:
            sink.on_event("bench", ev)
            if ev.get("kind") == RECLUSTER:
                sink.on_recluster("bench", learner)
        in_sink += time.thread_time() - s0
    if sink is not None:
        s0 = time.thread_time()
        sink.close()
        in_sink += time.thread_time() - s0
    return {"wall": time.perf_counter() - w0, "cpu": time.process_time() - c0, "sink": in_sink}


def main(argv: list[str] | None = None) -> int:
    """Print a JSON line: samples/s without and with the sink, and the overhead ratios."""
    from hsmc.sim import WallWorld, preset
    from hsmc.sinks.rerun_sink import RerunSink

    p = argparse.ArgumentParser(prog="python -m benchmarks.rerun_overhead", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=40_000)
    p.add_argument("--scenario", default="translate5")
    p.add_argument("--every", type=int, default=10)
    p.add_argument("--repeat", type=int, default=2, help="alternate runs, keep the fastest")
    a = p.parse_args(argv)
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    world = WallWorld(preset(a.scenario), seed=0)
    chunks = [world.step(100) for _ in range(a.steps // 100)]
    base: list[dict[str, float]] = []
    with_sink: list[dict[str, float]] = []
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "bench.rrd")
        for _ in range(max(1, a.repeat)):
            base.append(_run(chunks, None))
            with_sink.append(_run(chunks, RerunSink(path, every=a.every)))
        size = os.path.getsize(path)
    b0 = min(base, key=lambda r: r["cpu"])
    s0 = min(with_sink, key=lambda r: r["cpu"])
    n = len(chunks) * 100
    print(json.dumps({
        "steps": n,
        "every": a.every,
        "learner_samples_per_s": round(n / min(r["wall"] for r in base)),
        "with_rerun_samples_per_s": round(n / min(r["wall"] for r in with_sink)),
        # CPU times are robust to other jobs on the machine; wall times are not
        "learner_cpu_us_per_sample": round(b0["cpu"] / n * 1e6, 2),
        "sink_calls_cpu_us_per_sample": round(s0["sink"] / n * 1e6, 2),
        "total_cpu_overhead": round(s0["cpu"] / b0["cpu"] - 1, 3),
        "sink_calls_overhead": round(s0["sink"] / b0["cpu"], 3),
        "wall_overhead": round(min(r["wall"] for r in with_sink)
                               / min(r["wall"] for r in base) - 1, 3),
        "rrd_bytes": size,
    }))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
