"""The fleet row of the service benchmark: many agents served by one ``hsmc learn`` process.

``python -m benchmarks.fleet`` (also run by ``python -m benchmarks.service``). N agents
(default 100) each publish single samples at R Hz (default 100), interleaved evenly, from
this process to one learner process over a private loopback zenoh network; every
estimate comes back here. Reported: sample -> estimate latency (p50, p99, max) over the
samples after each agent's warm-up, re-clusterings seen, and the learner process's
resident set size (VmRSS) idle (after a warm-up agent) and at the end, per agent.

A fleet is what a learner process should serve (issue 10: p99 <= 10 ms, <= 30 MiB per
agent); one sample per message at 10 kHz in total also shows the learner's fixed cost
per ``learn_many`` call, which batches of 100 hide.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import threading
import time
from typing import Any

import numpy as np

from hsmc.events import RECLUSTER
from hsmc.service import loopback

__all__ = ["fleet", "rss_mib", "main"]


def rss_mib(pid: int) -> float:
    """Resident set size of process ``pid``, MiB (Linux /proc); NaN once it has exited."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def _messages(n_agents: int, steps: int, scenario: str) -> list[list[bytes]]:
    """Every agent's single-sample protobuf messages (its own world seed), encoded ahead
    so that the publishing loop only puts."""
    from hsmc import wire
    from hsmc.sim import WallWorld, preset
    from hsmc.types import SampleBatch

    out = []
    for a in range(n_agents):
        c = WallWorld(preset(scenario), seed=a).step(steps)
        out.append([wire.encode_samples(SampleBatch(c.seq[i : i + 1], c.t[i : i + 1],
                                                    c.motor[i : i + 1], c.sensor[i : i + 1]))
                    for i in range(steps)])
    return out


def _drain(recv: list, done: threading.Event, quiet: float = 3.0, limit: float = 300.0) -> None:
    """Wait for the estimates still on their way: until all are in, or none has arrived
    for ``quiet`` seconds (an agent's first estimates can be lost before its publisher is
    matched), at most ``limit`` seconds."""
    deadline = time.monotonic() + limit
    seen, last = -1, time.monotonic()
    while not done.is_set() and time.monotonic() < deadline:
        if len(recv) != seen:
            seen, last = len(recv), time.monotonic()
        elif time.monotonic() - last > quiet:
            return
        done.wait(0.2)


def fleet(n_agents: int = 100, rate: float = 100.0, seconds: float = 30.0,
          scenario: str = "translate5", sets: list[str] = (), recluster: str = "thread",
          warmup: int = 1000, workers: int = 1, queue: int = 1024,
          job_threads: int = 2) -> dict[str, Any]:
    """Run the fleet once; latency percentiles over samples >= ``warmup`` of each agent."""
    import zenoh

    from hsmc import wire

    from .service import WARM, _hsmc, _wait_learner, _warm_up

    steps = int(rate * seconds)
    msgs = _messages(n_agents, steps, scenario)
    ep = loopback.endpoint(loopback.free_port())
    flags = [f for item in sets for f in ("--set", item)]
    learner = _hsmc("learn", "-l", ep, "--no-multicast-scouting", "--recluster", recluster,
                    "--recluster-workers", str(workers), "--queue", str(queue),
                    "--job-threads", str(job_threads),
                    "--max-samples", str(n_agents * steps + WARM), *flags)
    sent = np.full((n_agents, steps), np.nan)
    recv: list[tuple[float, str, bytes, str]] = []
    n_rec = [0]
    rss: list[float] = []
    try:
        with loopback.session(connect=ep) as s:
            done = threading.Event()

            def on_est(sample: Any) -> None:
                recv.append((time.perf_counter(), str(sample.key_expr),
                             sample.payload.to_bytes(), str(sample.encoding)))
                if len(recv) >= n_agents * steps:
                    done.set()

            def on_event(sample: Any) -> None:
                if json.loads(sample.payload.to_bytes()).get("kind") == RECLUSTER:
                    n_rec[0] += 1

            with (s.declare_subscriber("hsmc/*/estimates", on_est),
                  s.declare_subscriber("hsmc/*/events", on_event)):
                _wait_learner(s)
                _warm_up(s, ep, scenario)
                recv.clear()  # the warm-up agent's estimates
                n_rec[0] = 0
                idle = rss_mib(learner.pid)
                block = zenoh.CongestionControl.BLOCK
                pubs = [s.declare_publisher(f"hsmc/fleet{a:03d}/samples",
                                            encoding=wire.SAMPLES_PROTOBUF,
                                            congestion_control=block)
                        for a in range(n_agents)]
                time.sleep(0.5)  # let the learner hear of the publishers
                total, period = n_agents * steps, 1.0 / (rate * n_agents)
                t0 = next_rss = time.perf_counter()
                for g in range(total):
                    a, i = g % n_agents, g // n_agents
                    delay = t0 + g * period - time.perf_counter()
                    if delay > 0:
                        time.sleep(delay)
                    sent[a, i] = time.perf_counter()
                    pubs[a].put(msgs[a][i])
                    if sent[a, i] >= next_rss:
                        rss.append(rss_mib(learner.pid))
                        next_rss += 1.0
                behind = time.perf_counter() - (t0 + total * period)
                _drain(recv, done)
                rss.append(rss_mib(learner.pid))
                for p in pubs:
                    p.undeclare()
    finally:
        try:
            learner.wait(timeout=60)
        except subprocess.TimeoutExpired:
            learner.kill()
            learner.wait()
    lat = np.full((n_agents, steps), np.nan)
    for t, key, payload, enc in recv:
        a = int(key.split("/")[1].removeprefix("fleet"))
        for q in wire.decode_estimates(payload, enc)["seq"].tolist():
            lat[a, q] = t - sent[a, q]
    ms = lat[:, warmup:] * 1e3
    end = float(np.nanmax(rss)) if rss else float("nan")
    return {
        "agents": n_agents, "rate_hz": rate, "seconds": seconds,
        "estimates": int(np.isfinite(lat).sum()), "expected": n_agents * steps,
        "p50_ms": float(np.nanpercentile(ms, 50)), "p99_ms": float(np.nanpercentile(ms, 99)),
        "max_ms": float(np.nanmax(ms)), "reclusterings": n_rec[0],
        "publisher_behind_s": round(float(behind), 3),
        "rss_idle_mib": round(idle, 1), "rss_end_mib": round(end, 1),
        "rss_per_agent_mib": round(end / n_agents, 2),
        "rss_added_per_agent_mib": round((end - idle) / n_agents, 2),
    }


def describe(r: dict[str, Any]) -> str:
    return (f"fleet: {r['agents']} agents x {r['rate_hz']:g} Hz, single samples, one learner "
            f"process ({r['estimates']}/{r['expected']} estimates, {r['reclusterings']} "
            f"re-clusterings, publisher {r['publisher_behind_s']} s behind at the end):\n"
            f"  latency after warm-up  p50 {r['p50_ms']:.2f} ms  p99 {r['p99_ms']:.2f} ms  "
            f"max {r['max_ms']:.0f} ms   (target p99 <= 10 ms)\n"
            f"  learner RSS  idle {r['rss_idle_mib']} MiB, end {r['rss_end_mib']} MiB: "
            f"{r['rss_per_agent_mib']} MiB per agent, {r['rss_added_per_agent_mib']} MiB added "
            f"per agent   (target <= 30 MiB per agent)")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.fleet", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--agents", type=int, default=100)
    p.add_argument("--rate", type=float, default=100.0, help="Hz per agent")
    p.add_argument("--seconds", type=float, default=30.0)
    p.add_argument("--scenario", default="translate5")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="FIELD=VALUE")
    p.add_argument("--recluster", choices=["thread", "process"], default="thread")
    p.add_argument("--recluster-workers", type=int, default=1, metavar="N",
                   help="the learner's re-clustering workers (shared by its agents)")
    p.add_argument("--job-threads", type=int, default=2, metavar="N",
                   help="the learner's --job-threads (a job's candidates scored at once)")
    p.add_argument("--queue", type=int, default=1024, metavar="N",
                   help="the learner's --queue (messages between zenoh and the learner)")
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    r = fleet(a.agents, a.rate, a.seconds, a.scenario, a.sets, a.recluster,
              workers=a.recluster_workers, queue=a.queue, job_threads=a.job_threads)
    print(json.dumps(r) if a.json else describe(r))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
