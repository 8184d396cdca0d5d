"""How a learner is saved and restored: its whole state as named arrays plus one
JSON-able ``meta`` record, and back.

A mixin of :class:`~hsmc.core.learner.Learner`, kept apart because it names every
field of the learner once (what a snapshot holds) and nothing else does: the stream and
the re-clustering code never need to read it. Derivable state (the windowed count
matrix) is rebuilt on load, not stored; a pending re-clustering is stored as its inputs
and re-submitted, so a resumed learner gives exactly the estimates of the original.
"""

from __future__ import annotations

import copy
from dataclasses import asdict
from typing import Any

import numpy as np

from .. import persist
from .config import LearnerConfig
from .contexts import ContextModels
from .memory import ContextMemory
from .recluster import Partition
from .spectral import Embedding
from .state_check import validate_state
from .tracker import IdTable
from .window import TransitionWindow

__all__ = ["Snapshots", "FORMAT"]

FORMAT = "hsmc-snapshot-1"  # the layout of state_dict(); snapshots record it
# config fields added since that format, with the value a snapshot without them ran with
# (not today's default): a resumed run goes on as the saved one would have
FORMER = {"early_apply_share": 0.25, "narrow_search": False, "score_budget": None}


def _config_of(meta: dict[str, Any]) -> LearnerConfig:
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else None
        raise ValueError(f"not an hsmc snapshot (format {got!r})")
    try:
        return LearnerConfig(**{**FORMER, **meta["config"]})
    except (TypeError, KeyError) as exc:
        raise ValueError(f"snapshot config: {exc}") from None


class Snapshots:
    """State, snapshot and file round-trips of a learner (``Learner`` inherits them)."""

    def state_dict(self) -> dict[str, Any]:
        """The whole state: named arrays plus ``meta``, one JSON-able record (copies).

        Derivable state (the windowed count matrix) is rebuilt on load, not stored. A
        pending re-clustering is stored as its inputs and re-submitted on load; the job is
        deterministic, so the restored learner gives exactly the estimates of the original.
        """
        a: dict[str, Any] = {}
        meta: dict[str, Any] = {
            "format": FORMAT, "config": asdict(self.config), "dims": self.dims,
            "n_samples": self.n_samples, "n_transitions": self.n_transitions,
            "n_duplicates": self.n_duplicates, "last_state": self.last_state,
            "version": self.version, "next_trigger": self.next_trigger,
            "events": self._events, "p_dup": self.p_dup, "interval": self.interval,
            "cusum": self.cusum, "expect": self.expect, "change_at": self.change_at,
            "recall_at": self.recall_at, "last_change": self.last_change,
            "next_ids": [t.next_id for t in self.tables], "partition": None, "pending": None,
        }
        if self.protos.ready:
            for k, v in self.protos.state_dict().items():
                a[f"protos.{k}"] = v
        a["warm"] = np.vstack(self._warm) if self._warm else np.zeros((0, 0))
        a["last_rates"] = self.last_rates if self.last_rates is not None else np.zeros(0)
        a["block_x"] = np.vstack(self._block_x) if self._block_x else np.zeros((0, 0))
        a["block_s"] = (np.concatenate(self._block_s) if self._block_s
                        else np.zeros(0, np.int64))
        for k, v in self.window.state_dict().items():
            a[f"window.{k}"] = v
        a["alpha"] = self.alpha
        active = ContextMemory(capacity=len(self.signatures) + 1,
                               ids=list(self.signatures), sigs=list(self.signatures.values()),
                               retired_at=[self.frozen.get(i, 0) for i in self.signatures])
        for name, mem in (("memory", self.memory), ("signatures", active)):
            for k, v in mem.state_dict().items():
                a[f"{name}.{k}"] = v
        if self.partition is None:
            a["marginal"] = self.marginal
        for i, t in enumerate(self.tables):
            a[f"level{i}.ids"] = t.ids
        if self.partition is not None:
            p = self.partition
            m = p.models
            a.update({"part.trans": m.trans, "part.entry": m.entry, "part.weights": m.weights,
                      "part.labels": p.labels})
            if m.follow is not None:
                a["part.follow"], a["part.near"] = m.follow, m.near
            if m.landing is not None:
                a["part.landing"] = m.landing
            for i, g in enumerate(p.level_maps):
                a[f"part.map{i}"] = g
            if p.embedding is not None:
                e = p.embedding
                a.update({"part.emb.values": e.values, "part.emb.vectors": e.vectors,
                          "part.emb.nodes": e.nodes})
                meta["emb_n_nodes"] = e.n_nodes
            if p.node_labels is not None:
                a["part.node_labels"] = p.node_labels
            meta["partition"] = {"switch": m.switch, "info": p.info,
                                 "n_maps": len(p.level_maps)}
        if self.pending is not None:
            pend = self.pending
            a["pending.states"], a["pending.labels"] = pend["states"], pend["labels"]
            if pend["neighbours"] is not None:
                a["pending.neighbours"] = pend["neighbours"]
            if pend.get("seeds") is not None:
                a["pending.seeds"] = pend["seeds"]
            if pend.get("motor") is not None:
                a["pending.motor"] = pend["motor"]
            meta["pending"] = {"apply_at": pend["apply_at"], "trigger": pend["trigger"],
                               "k_hint": pend["k_hint"], "recent": pend["recent"],
                               "steady": pend["steady"], "narrow": pend.get("narrow", False)}
        a = {k: np.array(v, copy=True) for k, v in a.items()}
        a["meta"] = copy.deepcopy(meta)
        return a

    def load_state(self, state: dict[str, Any]) -> None:
        """Become the learner ``state`` (from :meth:`state_dict`) describes; its config must
        be this learner's (:meth:`from_state` takes it from the state). A pending
        re-clustering is re-submitted to this learner's executor."""
        meta = state["meta"]
        cfg = _config_of(meta)
        if cfg != self.config:
            raise ValueError("the state was saved with another config (use Learner.from_state)")
        validate_state(state, cfg)  # any damage: one ValueError naming the field
        a = state
        self.dims = tuple(meta["dims"]) if meta["dims"] else None
        for key in ("n_samples", "n_transitions", "n_duplicates", "last_state", "version",
                    "next_trigger", "p_dup", "interval", "cusum", "expect", "change_at"):
            setattr(self, key, meta[key])
        self.recall_at = int(meta.get("recall_at", -1))  # older snapshots: none pending
        self.last_change = int(meta.get("last_change", -1))  # older snapshots: none kept
        self._events = copy.deepcopy(meta["events"])
        self.protos = self._new_prototypes()
        if "protos.centers" in a:
            self.protos.load_state({k[7:]: v for k, v in a.items() if k.startswith("protos.")},
                                   self.dims[0])
        self._warm = [np.array(a["warm"])] if a["warm"].size else []
        rates = a.get("last_rates")  # absent in snapshots from before change channels
        self.last_rates = (np.array(rates, dtype=float) if rates is not None and rates.size
                           else None)
        self._block_x = [np.array(a["block_x"])] if a["block_x"].size else []
        self._block_s = [a["block_s"].astype(np.int64)] if a["block_s"].size else []
        self.window = TransitionWindow(cfg.window + 1)
        self.window.load_state({k: a[f"window.{k}"] for k in ("states", "labels", "total",
                                                              "points") if f"window.{k}" in a})
        self.counts = self._window_counts()
        self.alpha = a["alpha"].astype(float)
        keys = ("ids", "points", "weights", "mass", "retired_at")  # (retired_at: newer)
        self.memory = ContextMemory(capacity=cfg.memory)
        self.memory.load_state({k: a[f"memory.{k}"] for k in keys if f"memory.{k}" in a})
        active = ContextMemory()
        active.load_state({k: a[f"signatures.{k}"] for k in keys if f"signatures.{k}" in a})
        self.signatures = dict(zip(active.ids, active.sigs, strict=True))
        self.frozen = {i: t for i, t in zip(active.ids, active.retired_at, strict=True) if t > 0}
        self.marginal = (a["marginal"].astype(float) if "marginal" in a
                         else np.zeros_like(self.counts))
        self.tables = [IdTable(a[f"level{i}.ids"].astype(np.int64), nxt)
                       for i, nxt in enumerate(meta["next_ids"])]
        self.partition = None
        pm = meta["partition"]
        if pm is not None:
            models = ContextModels(a["part.trans"], a["part.entry"], a["part.weights"],
                                   pm["switch"], cfg.commands, a.get("part.follow"),
                                   a.get("part.near"), a.get("part.landing"),
                                   cfg.switch_landing if "part.landing" in a else 0.0)
            emb = None
            if "part.emb.values" in a:
                emb = Embedding(a["part.emb.values"], a["part.emb.vectors"],
                                a["part.emb.nodes"], meta["emb_n_nodes"])
            maps = [a[f"part.map{i}"].astype(np.int64) for i in range(pm["n_maps"])]
            self.partition = Partition(models, a["part.labels"].astype(np.int64), maps, emb,
                                       a.get("part.node_labels"), copy.deepcopy(pm["info"]))
        self.pending = None
        pend = meta["pending"]
        if pend is not None:
            states = a["pending.states"].astype(np.int64)
            prev = self.partition.models if self.partition is not None else None
            nbrs = (a["pending.neighbours"].astype(np.int64) if "pending.neighbours" in a
                    else None)
            steady = bool(pend.get("steady", False))  # older snapshots: a full job
            narrow = bool(pend.get("narrow", False))  # ... with the whole k search
            seeds = (a["pending.seeds"].astype(np.int64) if "pending.seeds" in a else None)
            motor = (a["pending.motor"].astype(float) if "pending.motor" in a
                     else None)  # older snapshots: the job without nearly disjoint manifolds
            future = self._submit(states, pend["k_hint"], prev, nbrs, pend["recent"], steady,
                                  seeds, motor, narrow)
            self.pending = {**pend, "future": future, "states": states, "neighbours": nbrs,
                            "steady": steady, "seeds": seeds, "motor": motor, "narrow": narrow,
                            "labels": a["pending.labels"].astype(np.int64)}

    @classmethod
    def from_state(cls, state: dict[str, Any], executor=None, job_map=None) -> Snapshots:
        """A learner in the state ``state`` (from :meth:`state_dict`), with its config."""
        lr = cls(_config_of(state["meta"]), executor=executor, job_map=job_map)
        lr.load_state(state)
        return lr

    def snapshot(self) -> bytes:
        """The whole state as ``.npz`` bytes (no pickle; see :mod:`hsmc.persist`)."""
        return persist.dumps(self.state_dict())

    @classmethod
    def from_snapshot(cls, data: bytes, executor=None, job_map=None) -> Snapshots:
        """A learner from :meth:`snapshot` bytes; ValueError if they are not a snapshot."""
        return cls.from_state(persist.loads(data), executor, job_map)

    def save(self, path) -> None:
        """Write the snapshot to ``path``, atomically (temp file, fsync, rename)."""
        persist.save(path, self.state_dict())

    @classmethod
    def load(cls, path, executor=None, job_map=None) -> Snapshots:
        """A learner from a snapshot file; ValueError naming the path if unreadable."""
        return persist.load(path, lambda state: cls.from_state(state, executor, job_map))
