"""Snapshots: the learner's whole state as named numpy arrays plus one JSON document.

Saved as ``.npz`` and read back with ``allow_pickle=False``, so a snapshot can never
execute code. Derivable state (the windowed count matrix) is rebuilt, not stored. A
pending re-clustering is stored as its inputs and re-submitted on load; the job is
deterministic, so the restored learner gives exactly the estimates of the original.
"""

from __future__ import annotations

import io
import json
from dataclasses import asdict
from typing import TYPE_CHECKING, Any

import numpy as np

from .contexts import ContextModels
from .recluster import Partition, recluster
from .spectral import Embedding
from .tracker import IdTable

if TYPE_CHECKING:
    from .learner import Learner

__all__ = ["to_arrays", "from_arrays", "dumps", "loads", "FORMAT"]

FORMAT = "hsmc-snapshot-1"


def to_arrays(lr: Learner) -> dict[str, np.ndarray]:
    """Every piece of learner state, as arrays; ``meta`` holds the JSON part."""
    a: dict[str, np.ndarray] = {}
    meta: dict[str, Any] = {
        "format": FORMAT, "config": asdict(lr.config), "dims": lr.dims,
        "n_samples": lr.n_samples, "n_transitions": lr.n_transitions,
        "n_duplicates": lr.n_duplicates, "last_state": lr.last_state, "version": lr.version,
        "next_trigger": lr.next_trigger, "events": lr._events, "p_dup": lr.p_dup,
        "interval": lr.interval,
        "next_ids": [t.next_id for t in lr.tables], "partition": None,
        "pending": None,
    }
    if lr.protos.ready:
        for k, v in lr.protos.state_dict().items():
            a[f"protos.{k}"] = v
    a["warm"] = np.vstack(lr._warm) if lr._warm else np.zeros((0, 0))
    a["block_x"] = np.vstack(lr._block_x) if lr._block_x else np.zeros((0, 0))
    a["block_s"] = np.concatenate(lr._block_s) if lr._block_s else np.zeros(0, np.int64)
    for k, v in lr.window.state_dict().items():
        a[f"window.{k}"] = v
    a["alpha"] = lr.alpha
    if lr.partition is None:
        a["marginal"] = lr.marginal
    for i, t in enumerate(lr.tables):
        a[f"level{i}.ids"] = t.ids
    if lr.partition is not None:
        p = lr.partition
        m = p.models
        a.update({"part.trans": m.trans, "part.entry": m.entry, "part.weights": m.weights,
                  "part.labels": p.labels})
        for i, g in enumerate(p.level_maps):
            a[f"part.map{i}"] = g
        if p.embedding is not None:
            e = p.embedding
            a.update({"part.emb.values": e.values, "part.emb.vectors": e.vectors,
                      "part.emb.nodes": e.nodes})
            meta["emb_n_nodes"] = e.n_nodes
        if p.node_labels is not None:
            a["part.node_labels"] = p.node_labels
        meta["partition"] = {"switch": m.switch, "info": p.info, "n_maps": len(p.level_maps)}
    if lr.pending is not None:
        pend = lr.pending
        a["pending.states"], a["pending.labels"] = pend["states"], pend["labels"]
        meta["pending"] = {"apply_at": pend["apply_at"], "trigger": pend["trigger"],
                           "k_hint": pend["k_hint"]}
    a["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    return a


def from_arrays(a: dict[str, np.ndarray], executor=None, cls=None) -> Learner:
    from .learner import Learner, LearnerConfig

    meta = json.loads(bytes(a["meta"]).decode())
    if meta.get("format") != FORMAT:
        raise ValueError(f"not an hsmc snapshot (format {meta.get('format')!r})")
    lr = (cls or Learner)(LearnerConfig(**meta["config"]), executor=executor)
    lr.dims = tuple(meta["dims"]) if meta["dims"] else None
    for key in ("n_samples", "n_transitions", "n_duplicates", "last_state", "version",
                "next_trigger", "p_dup", "interval"):
        setattr(lr, key, meta[key])
    lr._events = meta["events"]
    if "protos.centers" in a:
        lr.protos.load_state({k: a[f"protos.{k}"] for k in ("centers", "counts", "stat")})
    lr._warm = [a["warm"]] if a["warm"].size else []
    lr._block_x = [a["block_x"]] if a["block_x"].size else []
    lr._block_s = [a["block_s"].astype(np.int64)] if a["block_s"].size else []
    lr.window.load_state({k: a[f"window.{k}"] for k in ("states", "labels", "total")})
    seq = lr.window.ordered()[0]
    lr.counts[:] = 0.0
    if len(seq) > 1:
        np.add.at(lr.counts, (seq[:-1], seq[1:]), 1.0)
    lr.alpha = a["alpha"].astype(float)
    if "marginal" in a:
        lr.marginal = a["marginal"].astype(float)
    lr.tables = [IdTable(a[f"level{i}.ids"].astype(np.int64), nxt)
                 for i, nxt in enumerate(meta["next_ids"])]
    pm = meta["partition"]
    if pm is not None:
        models = ContextModels(a["part.trans"], a["part.entry"], a["part.weights"],
                               pm["switch"])
        emb = None
        if "part.emb.values" in a:
            emb = Embedding(a["part.emb.values"], a["part.emb.vectors"], a["part.emb.nodes"],
                            meta["emb_n_nodes"])
        maps = [a[f"part.map{i}"].astype(np.int64) for i in range(pm["n_maps"])]
        lr.partition = Partition(models, a["part.labels"].astype(np.int64), maps, emb,
                                 a.get("part.node_labels"), pm["info"])
    pend = meta["pending"]
    if pend is not None:
        states = a["pending.states"].astype(np.int64)
        prev = lr.partition.models if lr.partition is not None else None
        future = lr.executor.submit(recluster, states, lr.config.n_prototypes,
                                    lr.config, pend["k_hint"], prev)
        lr.pending = {**pend, "future": future, "states": states,
                      "labels": a["pending.labels"].astype(np.int64)}
    return lr


def dumps(lr: Learner) -> bytes:
    """The snapshot as compressed ``.npz`` bytes."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **to_arrays(lr))
    return buf.getvalue()


def loads(data: bytes, executor=None, cls=None) -> Learner:
    """A learner from :func:`dumps` bytes; ValueError if they are not a snapshot."""
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError) as exc:
        raise ValueError(f"not a readable hsmc snapshot: {exc}") from None
    if "meta" not in arrays:
        raise ValueError("not an hsmc snapshot (no meta record)")
    return from_arrays(arrays, executor, cls)
