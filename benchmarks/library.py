"""The library's speed, as figures and ratios measured in one run:
``python -m benchmarks.library`` (``make bench``).

- ingestion between re-clusterings (default config, 2-D samples, batches of 100);
- amortized over a whole run including all its re-clusterings;
- one full re-clustering job on the default window;
- spectral partition of a planted 4 096-node graph vs default scikit-learn
  ``SpectralClustering(affinity="precomputed")`` on the same graph, with ARI.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from hsmc import Learner, LearnerConfig
from hsmc.core.recluster import recluster
from hsmc.core.spectral import spectral_partition
from hsmc.evaluation.metrics import adjusted_rand
from hsmc.sim import WallWorld, preset

__all__ = ["run_bench", "main"]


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


def _feed(learner: Learner, chunk, start: int, stop: int, batch: int) -> float:
    t0 = time.perf_counter()
    for i in range(start, stop, batch):
        learner.learn_many(chunk.motor[i : i + batch], chunk.sensor[i : i + batch])
    return time.perf_counter() - t0


def run_bench(steps: int = 60000, batch: int = 100, sklearn: bool = True) -> dict:
    from threadpoolctl import threadpool_limits

    out: dict = {}
    chunk = WallWorld(preset("translate5"), seed=0).step(steps)

    def say(what: str) -> None:  # progress on stderr: the whole benchmark takes minutes
        print(f"benchmarks.library: {what}", file=sys.stderr, flush=True)

    with threadpool_limits(1):
        # amortized: a whole run with its re-clusterings
        say(f"amortized run ({steps} steps)")
        lr = Learner()
        dt = _feed(lr, chunk, 0, steps, batch)
        out["amortized_samples_per_s"] = steps / dt
        out["reclusterings"] = lr.version
        # between re-clusterings: after the first partition, none due in the timed part;
        # best of three passes (the machine is shared: the best is the least disturbed)
        rates = []
        say("ingestion between re-clusterings (3 passes)")
        for _ in range(3):
            lr = Learner(LearnerConfig(recluster_every=10**9))
            _feed(lr, chunk, 0, 20000, batch)
            rates.append((steps - 20000) / _feed(lr, chunk, 20000, steps, batch))
        out["ingest_samples_per_s"] = max(rates)
        out["ingest_samples_per_s_median"] = float(np.median(rates))
        # one full re-clustering job of the default window
        states = lr.state_dict()["window.states"]  # the window, oldest first
        say("one re-clustering job, cold and warm")
        nbrs = lr.protos.neighbours(lr.config.neighbours) if lr.config.neighbours else None
        t0 = time.perf_counter()
        recluster(states, lr.config.n_prototypes, lr.config, None, None, nbrs)
        out["recluster_job_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        recluster(states, lr.config.n_prototypes, lr.config, 5, None, nbrs)
        out["recluster_job_warm_s"] = time.perf_counter() - t0
        out["recluster_window_transitions"] = int(len(states) - 1)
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


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.library", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=60000)
    p.add_argument("--batch", type=int, default=100)
    p.add_argument("--no-sklearn", action="store_true", help="skip the sklearn baseline")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    res = run_bench(args.steps, args.batch, not args.no_sklearn)
    if args.json:
        print(json.dumps(res))
    else:
        for k, v in res.items():
            print(f"{k:32s} {v:,.4g}" if isinstance(v, float) else f"{k:32s} {v}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
