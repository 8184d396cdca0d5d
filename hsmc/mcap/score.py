"""``hsmc score FILE.mcap``: ARI of the recorded estimates against the recorded truth.

Why from the file: a recording made by ``hsmc learn --mcap`` (or ``hsmc record`` of a live
run) holds both the simulator's truth and the learner's estimates, so a run can be scored
long after it ended, by the same per-sample adjusted Rand index ``hsmc eval`` reports:
per level, over the samples after the first ``--skip`` fraction of the run.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from typing import Any

import numpy as np

from ..wire import keys
from .channels import RUN_METADATA
from .reader import McapFileError, iter_mcap

__all__ = ["register", "run", "score"]


def _distance_range(path: str) -> tuple[float, float]:
    """The continuous world's distance range: from the run metadata if recorded, else the
    simulator's default."""
    from hsmc.sim.wall import WorldConfig

    from .info import info

    try:
        world = json.loads(info(path)["metadata"].get(RUN_METADATA, {}).get("world", "{}"))
        lo, hi = world["distance_range"]
        return float(lo), float(hi)
    except (KeyError, TypeError, ValueError):
        return WorldConfig().distance_range


def score(path: str, skip: float = 0.5) -> dict[str, Any]:
    """Per agent: samples scored and ARI per level. The truth is the configuration index,
    or for the continuous world the wall distance in 10 equal bins (as ``hsmc eval``).
    Raises :class:`McapFileError` on a damaged file, ``ValueError`` on undecodable data."""
    from hsmc import wire
    from hsmc.evaluation.metrics import adjusted_rand
    from hsmc.evaluation.truth import distance_bins

    distance_range = _distance_range(path)
    truth: dict[str, list[tuple[np.ndarray, np.ndarray]]] = defaultdict(list)
    ests: dict[str, list[tuple[np.ndarray, np.ndarray]]] = defaultdict(list)
    bad = 0
    for key, payload, enc, _t in iter_mcap(path):
        ak = keys.split(key)
        if ak is None or ak[1] not in (keys.TRUTH, keys.ESTIMATES):
            continue
        try:
            if ak[1] == keys.TRUTH:
                tb = wire.decode_truth(payload, enc)
                cfg = np.asarray(tb.config)
                if np.all(cfg < 0):  # continuous world: bins of d, as hsmc eval does
                    cfg = distance_bins(tb.d, distance_range)
                truth[ak[0]].append((np.asarray(tb.seq), cfg))
            else:
                e = wire.decode_estimates(payload, enc)
                ests[ak[0]].append((np.asarray(e["seq"]), np.asarray(e["contexts"])))
        except ValueError:
            bad += 1
    if not ests:
        raise ValueError(f"{path}: no estimates channel (record with hsmc learn --mcap)")
    if not truth:
        raise ValueError(
            f"{path}: no truth channel to score against (hsmc learn --mcap records "
            "hsmc/<agent>/truth when it is published; or record the run with hsmc record)"
        )
    out: dict[str, Any] = {"file": path, "skip": skip, "undecodable": bad, "agents": {}}
    for agent, parts in sorted(ests.items()):
        if agent not in truth:
            out["agents"][agent] = {"samples": 0, "ari": [], "note": "no truth channel"}
            continue
        tseq = np.concatenate([p[0] for p in truth[agent]])
        tcfg = np.concatenate([p[1] for p in truth[agent]])
        eseq = np.concatenate([p[0] for p in parts])
        levels = max(p[1].shape[1] for p in parts)
        ectx = np.concatenate(
            [np.pad(p[1], ((0, 0), (0, levels - p[1].shape[1])), constant_values=-1)
             for p in parts]
        )
        # last estimate per seq wins (a replay may repeat), keep only seqs with truth
        _, last = np.unique(eseq[::-1], return_index=True)
        keep = len(eseq) - 1 - last
        eseq, ectx = eseq[keep], ectx[keep]
        tu, ti = np.unique(tseq, return_index=True)
        pos = np.searchsorted(tu, eseq)
        ok = (pos < len(tu)) & (tu[np.minimum(pos, len(tu) - 1)] == eseq)
        eseq, ectx, cfg = eseq[ok], ectx[ok], tcfg[ti[pos[ok]]]
        start = int(len(eseq) * skip)
        eseq, ectx, cfg = eseq[start:], ectx[start:], cfg[start:]
        if len(cfg) == 0 or np.all(cfg < 0):
            aris = [None] * levels
        else:
            aris = [round(adjusted_rand(cfg, ectx[:, lv]), 4) for lv in range(levels)]
        out["agents"][agent] = {"samples": int(len(eseq)), "ari": aris}
    return out


def run(args: argparse.Namespace) -> int:
    """The ``hsmc score`` command: a table (or ``--json``); exit 3 below ``--min-ari``."""
    try:
        res = score(args.file, args.skip)
    except (McapFileError, ValueError) as exc:
        print(f"hsmc score: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(res))
    else:
        for agent, r in res["agents"].items():
            aris = ", ".join(
                f"level {i + 1} {'n/a' if a is None else f'{a:.3f}'}"
                for i, a in enumerate(r["ari"])
            )
            print(f"{agent}: {r['samples']} samples scored, ARI {aris or r.get('note', '')}")
    if args.min_ari is not None:
        level1 = [
            r["ari"][0] for r in res["agents"].values() if r["ari"] and r["ari"][0] is not None
        ]
        if not level1 or min(level1) < args.min_ari:
            got = "no level-1 ARI" if not level1 else f"level-1 ARI {min(level1):.3f}"
            print(f"hsmc score: FAIL: {got} below --min-ari {args.min_ari}", file=sys.stderr)
            return 3
    return 0


def register(subparsers: Any) -> None:
    """Add ``hsmc score``."""
    p = subparsers.add_parser(
        "score",
        help="ARI of recorded estimates against recorded truth",
        description="Score a recording: the per-sample adjusted Rand index of the recorded "
        "estimates against the recorded truth, per agent and level (exit 1 on a damaged "
        "file or when there is no truth; exit 3 below --min-ari).",
    )
    p.add_argument("file", metavar="FILE.mcap")
    p.add_argument("--skip", type=float, default=0.5, metavar="F",
                   help="ignore the first fraction F of the scored samples (default 0.5)")
    p.add_argument("--min-ari", type=float, metavar="X",
                   help="exit 3 if the level-1 ARI of any agent is below X")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=run)
