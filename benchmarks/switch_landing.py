"""Where a switch lands, measured on held-out data: ``python -m benchmarks.switch_landing``.

translate2-far at sigma_m 0.25 (walls 1.0 and 3.0, a slow heading walk) loses its two
contexts at the job of sample 8 400: k = 1 predicts the held-out quarter better than
the two walls in effect. In the switching model a switch into context c lands on state
j by c's entry distribution (its occupancy), wherever the switch came from; one chain
over all states has seen, in its rows, where a switch from each state lands (the other
wall at the same heading). This probe takes that job's window and scores the held-out
spans of the one-context and the two-context fits under three landings of a switch
from state i to state j in context c, the same for both fits:

- by occupancy (the learner's model): ``entry[j, c]``;
- by the single chain's row, restricted to c: ``entry[j, c] row[i, j] / Z[i, c]``;
- a mixture of the two, ``entry[j, c] (lam row[i, j] / Z[i, c] + 1 - lam)``.

The fits are the learner's (occupancy landing, flat switch weights, no succession
matrix); only the scoring changes, so this bounds what a landing model would do, it
does not implement one. A measurement, not a timed benchmark.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from hsmc import Learner
from hsmc.core.contexts import ContextModels, posteriors
from hsmc.core.heldout import Scorer, dense, fit_labels
from hsmc.core.learner import InlineExecutor
from hsmc.core.recursion import forward
from hsmc.sim import make_world

__all__ = ["main"]


class _Capture(InlineExecutor):
    """The learner's inline executor, keeping every job's arguments and partition."""

    def __init__(self) -> None:
        self.jobs: list[tuple[tuple, object]] = []

    def submit(self, fn, *args, **kw):
        done = super().submit(fn, *args, **kw)
        self.jobs.append((args, done.result()))
        return done


def _spans(models: ContextModels, sc: Scorer, prev, cur, row, lam: float | None):
    """Held-out log-likelihoods (nats) of ``sc``'s spans, the filter restarted at each."""
    k = models.n_contexts
    z = row @ models.entry  # (P, k): a row's mass on each context's states
    out = []
    for a, b in sc.spans:
        pv, ds = prev[a:b], cur[a:b]
        stay = (1.0 - models.switch) * models.trans[pv, ds]
        land = models.entry[ds]
        if lam is not None:
            land = land * (lam * row[pv, ds][:, None] / z[pv] + (1.0 - lam))
        sw = models.switch * models.weights[None, :] * land
        out.append(forward(stay, sw, np.full(k, 1.0 / k))[1])
    return np.concatenate(out)


def probe(seed: int, steps: int = 14000) -> list[tuple[str, float, float, float, float]]:
    """Rows (landing, k = 1, k = 2, their paired difference, its standard error) at the
    first job where two contexts in effect became one."""
    cap = _Capture()
    learner = Learner(executor=cap)
    chunk = make_world("translate2-far", seed, sigma_m=0.25).step(steps)
    for i in range(0, steps, 100):
        learner.learn_many(chunk.motor[i:i + 100], chunk.sensor[i:i + 100])
    job = next(((args, out) for args, out in cap.jobs if out.models.n_contexts == 1
                and args[4] is not None and args[4].n_contexts == 2), None)
    if job is None:
        return []
    (states, n_states, cfg, _, in_effect, nbrs, *_), _ = job
    prev, cur = states[:-1], states[1:]
    sc = Scorer(states, n_states, cfg, nbrs)
    walls = dense(posteriors(in_effect, prev, cur)[0].argmax(1))
    tr = sc.train

    def fit(labels):
        return fit_labels(prev[tr], cur[tr], dense(labels[tr]), n_states, cfg,
                          n_iter=cfg.em_iter_search, nbrs=nbrs)[0]

    one, two = fit(np.zeros_like(walls)), fit(walls)
    row = one.trans[:, :, 0]  # the single chain's rows, back-off included
    rows = []
    for name, lam in (("occupancy", None), ("row", 1.0), ("mix 0.3", 0.3), ("mix 0.5", 0.5)):
        a, b = _spans(one, sc, prev, cur, row, lam), _spans(two, sc, prev, cur, row, lam)
        d = b - a
        rows.append((name, float(a.mean()), float(b.mean()), float(d.mean()),
                     float(d.std() / np.sqrt(len(d)))))
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="0-2", help="e.g. 0-2 or 0,3")
    args = p.parse_args(argv)
    lo, _, hi = args.seeds.partition("-")
    seeds = (range(int(lo), int(hi) + 1) if hi else
             [int(s) for s in args.seeds.split(",")])
    print("held-out nats a transition, k = 1 against the two walls (k = 2), per landing")
    for seed in seeds:
        print(f"benchmarks.switch_landing: seed {seed}", file=sys.stderr, flush=True)
        rows = probe(seed)
        if not rows:
            print(f"seed {seed}: no job turned two contexts into one")
        for name, a, b, d, se in rows:
            print(f"seed {seed}  {name:10s} k=1 {a:.4f}  k=2 {b:.4f}  k=2 - k=1 {d:+.4f}"
                  f" +- {se:.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
