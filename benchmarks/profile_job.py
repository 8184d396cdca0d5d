"""Where a re-clustering job spends its time: ``python -m benchmarks.profile_job``
(``make profile``).

Runs the default learner on translate-rotate-3x2 until its window is full, then profiles
one cold job (no previous partition), one warm job (the partition in effect as a
candidate), one narrow search (the job of a growing window whose partition held: k
around the previous k) and one steady re-fit (the job while nothing changes) on that
window with
cProfile, and prints the cumulative time of each stage:
the spectral embedding and NJW labels, the held-out scores of the candidates (k search,
warm and change-aware candidates, clone merges), the final EM fits, the meta-state levels,
and the id matching of the learner. One BLAS thread, as the learner runs in the service.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats

from hsmc import Learner
from hsmc.core import recluster as job
from hsmc.sim import WallWorld, preset

__all__ = ["profile_job", "main"]

STAGES = {  # stage -> (module file suffix, function names), or several such pairs
    "spectral embedding (eigsh)": ("core/spectral.py", ("embed",)),
    "NJW labels (cluster_qr + k-means)": ("core/spectral.py", ("njw_labels",)),
    "held-out scores (all candidates)": ("core/heldout.py", ("_score",)),
    "  of which clone merges": ("core/recluster.py", ("_merge_clones",)),
    "EM fits (all, incl. held-out)": ("core/contexts.py", ("fit_models",)),
    "  leave-one-out factors": ("core/contexts.py", ("loo_factors",)),
    "  forward-backward": ("core/recursion.py", ("forward", "backward", "forward_mixes")),
    "  posteriors and M-step": (("core/em_kernels.py",
                                 ("posterior_step", "posterior_follow", "estimate_step")),
                                ("core/cell_kernels.py", ("estimate_cells",))),
    "    of which at scores' cells": ("core/cell_kernels.py", ("estimate_cells",)),
    "meta-state levels": ("core/hierarchy.py", ("meta_levels",)),
    "id matching (Hungarian)": ("core/tracker.py", ("match_ids",)),
}


def _stage_times(stats: pstats.Stats) -> dict[str, float]:
    out = {}
    for stage, spec in STAGES.items():
        parts = spec if isinstance(spec[0], tuple) else (spec,)  # one or more (file, names)
        out[stage] = sum(v[3] for (f, _, n), v in stats.stats.items()
                         for suffix, names in parts if f.endswith(suffix) and n in names)
    return out


def profile_job(steps: int = 40000) -> dict:
    from threadpoolctl import threadpool_limits

    from hsmc.core.tracker import match_ids

    lr = Learner()
    chunk = WallWorld(preset("translate-rotate-3x2"), seed=0).step(steps)
    for i in range(0, steps, 100):
        lr.learn_many(chunk.motor[i : i + 100], chunk.sensor[i : i + 100])
    states = lr.state_dict()["window.states"]
    nbrs = lr.protos.neighbours(lr.config.neighbours)
    prev = lr.models
    out: dict = {"window_transitions": int(len(states) - 1)}
    with threadpool_limits(1):
        for name, hint, models, steady, narrow in (
                ("cold", None, None, False, False), ("warm", prev.n_contexts, prev, False, False),
                ("narrow", prev.n_contexts, prev, False, True),
                ("steady", prev.n_contexts, prev, True, False)):
            pr = cProfile.Profile()
            pr.enable()
            part = job.recluster(states, lr.config.n_prototypes, lr.config, hint, models, nbrs,
                                 steady=steady, narrow=narrow,
                                 motor=lr.motor_coordinates())
            match_ids(lr.tables[0], lr.window.ordered()[1][1:], part.labels,
                      part.models.n_contexts)
            pr.disable()
            st = pstats.Stats(pr)
            out[name] = {"total_s": st.total_tt, **_stage_times(st)}
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=40000)
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    res = profile_job(args.steps)
    if args.json:
        print(json.dumps(res))
        return 0
    print(f"re-clustering job on a {res['window_transitions']}-transition window "
          "(translate-rotate-3x2), seconds (cumulative, cProfile):")
    print(f"{'stage':40s} {'cold':>8s} {'warm':>8s} {'narrow':>8s} {'steady':>8s}")
    for stage in ["total_s", *STAGES]:
        label = "whole job" if stage == "total_s" else stage
        print(f"{label:40s}" + "".join(f" {res[j][stage]:8.3f}"
                                       for j in ("cold", "warm", "narrow", "steady")))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
