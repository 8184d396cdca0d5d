"""Measure what rerun logging costs the learner: ``python -m hsmc.recording.bench_rerun``.

Runs the same simulated stream (batches of 100) through ``Learner.learn_many`` twice, once
alone and once feeding a :class:`~hsmc.sinks.rerun_sink.RerunSink` the way the service does
(truth, samples, estimates, events, re-clusterings). Reports wall time and process CPU time
(which includes rerun's own encoder threads), so the overhead is not hidden on the second core.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from typing import Any


def _run(chunks: list[Any], sink: Any | None) -> tuple[float, float]:
    from hsmc import Learner
    from hsmc.types import SampleBatch, TruthBatch

    learner = Learner()
    w0, c0 = time.perf_counter(), time.process_time()
    for c in chunks:
        est = learner.learn_many(c.motor, c.sensor)
        if sink is None:
            learner.pop_events()
            continue
        sb = SampleBatch(c.seq, c.t, c.motor, c.sensor)
        sink.on_truth("bench", TruthBatch(c.seq, c.config, c.d, c.phi), b"", "")
        sink.on_samples("bench", sb, b"", "")
        sink.on_estimates("bench", sb, est, b"", "")
        for ev in learner.pop_events():
            sink.on_event("bench", ev)
            if ev.get("kind") == "recluster":
                sink.on_recluster("bench", learner)
    if sink is not None:
        sink.close()
    return time.perf_counter() - w0, time.process_time() - c0


def main(argv: list[str] | None = None) -> int:
    """Print a JSON line: samples/s without and with the sink, and the overhead ratios."""
    from hsmc.core.world import WallWorld, preset
    from hsmc.sinks.rerun_sink import RerunSink

    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--steps", type=int, default=40_000)
    p.add_argument("--scenario", default="translate5")
    p.add_argument("--every", type=int, default=10)
    p.add_argument("--repeat", type=int, default=2, help="alternate runs, keep the fastest")
    a = p.parse_args(argv)
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    world = WallWorld(preset(a.scenario), seed=0)
    chunks = [world.step(100) for _ in range(a.steps // 100)]
    base: list[tuple[float, float]] = []
    with_sink: list[tuple[float, float]] = []
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "bench.rrd")
        for _ in range(max(1, a.repeat)):
            base.append(_run(chunks, None))
            with_sink.append(_run(chunks, RerunSink(path, every=a.every)))
        size = os.path.getsize(path)
    (base_w, base_c), (sink_w, sink_c) = min(base), min(with_sink)
    n = len(chunks) * 100
    print(json.dumps({
        "steps": n,
        "every": a.every,
        "learner_samples_per_s": round(n / base_w),
        "with_rerun_samples_per_s": round(n / sink_w),
        "wall_overhead": round(sink_w / base_w - 1, 3),
        "cpu_overhead": round(sink_c / base_c - 1, 3),
        "rrd_bytes": size,
    }))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
