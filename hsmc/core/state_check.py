"""Validation of a learner state (``Learner.state_dict``) before anything runs on it.

A snapshot is input like any other: a tampered or damaged one must give one ``ValueError``
naming the field -- never a traceback of another type, a crash of the compiled filter (an
``alpha`` shorter than the number of contexts wrote past its end), or a learner that loads
and then fails or stalls. Every array is checked for shape, dtype and range against the
config and against the other arrays; every meta field for type and range.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["validate_state"]

N_POINTS_MAX = 4096  # points per stored context signature
MAX_EVENTS = 100_000
MAX_COUNT = 2**62
MAX_FLOAT = 1e100  # no learned quantity comes near; squares of it still fit a float
NEWER_MEMORY_KEYS = {"retired_at"}  # memory arrays older snapshots lack (0: unknown)


def _memory_keys() -> set[str]:
    """The arrays a context memory stores (asked of the class, so the check follows it)."""
    from .memory import ContextMemory

    return set(ContextMemory().state_dict())


class _Bad(ValueError):
    pass


def _fail(field: str, what: str) -> None:
    raise _Bad(f"snapshot field {field!r}: {what}")


def _int(meta: dict[str, Any], name: str, lo: int | None = 0, hi: int | None = MAX_COUNT,
         none: bool = False) -> int | None:
    if name not in meta:
        _fail(name, "missing")
    v = meta[name]
    if v is None and none:
        return None
    if isinstance(v, bool) or not isinstance(v, int | np.integer):
        _fail(name, f"expected an integer, got {type(v).__name__}")
    v = int(v)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        _fail(name, f"{v} outside {lo}..{hi}")
    return v


def _float(meta: dict[str, Any], name: str, lo: float | None = None,
           hi: float | None = None) -> float:
    if name not in meta:
        _fail(name, "missing")
    v = meta[name]
    if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer):
        _fail(name, f"expected a number, got {type(v).__name__}")
    v = float(v)
    if not math.isfinite(v):
        _fail(name, "not finite")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        _fail(name, f"{v} outside {lo}..{hi}")
    return v


def _arr(state: dict[str, Any], name: str, kind: str, ndim: int,
         shape: tuple[int | None, ...] | None = None) -> np.ndarray:
    """The array ``name``: ``kind`` "f" (finite floats) or "i" (integers), ``ndim``
    dimensions, and ``shape`` (None entries: any length)."""
    if name not in state:
        _fail(name, "missing")
    a = state[name]
    if not isinstance(a, np.ndarray):
        _fail(name, f"expected an array, got {type(a).__name__}")
    if kind == "f" and a.dtype.kind not in "fiu" or kind == "i" and a.dtype.kind not in "iu":
        _fail(name, f"wrong dtype {a.dtype}")
    if a.ndim != ndim:
        _fail(name, f"expected {ndim} dimension(s), got shape {a.shape}")
    if shape is not None:
        for got, want in zip(a.shape, shape, strict=True):
            if want is not None and got != want:
                want_s = tuple("*" if w is None else w for w in shape)
                _fail(name, f"shape {a.shape}, expected {want_s}")
    if kind == "f" and a.size and not np.isfinite(a).all():
        _fail(name, "non-finite value")
    if kind == "f" and a.size and float(np.abs(a).max()) > MAX_FLOAT:
        _fail(name, f"magnitude beyond {MAX_FLOAT:g}")
    if kind == "i" and a.dtype.kind == "u" and a.size and a.max() > np.iinfo(np.int64).max:
        _fail(name, "value beyond int64")
    return a


def _range(name: str, a: np.ndarray, lo: float, hi: float) -> None:
    """Every value of ``a`` in [lo, hi) for integers, [lo, hi] for floats."""
    if not a.size:
        return
    top_ok = a.max() < hi if a.dtype.kind in "iu" else a.max() <= hi
    if a.min() < lo or not top_ok:
        _fail(name, f"values {a.min()}..{a.max()} outside {lo}..{hi}")


def _prob(name: str, a: np.ndarray, axis: int | None = None, tol: float = 1e-9) -> None:
    """Probabilities; with ``axis``, distributions that sum to 1 along it."""
    _range(name, a, -tol, 1.0 + tol)
    if axis is not None and a.size and not np.allclose(a.sum(axis=axis), 1.0, atol=1e-6):
        _fail(name, f"does not sum to 1 along axis {axis}")


def validate_state(state: Any, config: Any) -> None:
    """Raise ValueError naming the first damaged field of ``state`` (a ``state_dict``)
    for a learner with ``config``; return None when the state is consistent."""
    try:
        _validate(state, config)
    except _Bad:
        raise
    except (TypeError, KeyError, IndexError, AttributeError, OverflowError, ValueError) as exc:
        raise ValueError(f"snapshot is damaged: {type(exc).__name__}: {exc}") from None


def _validate(state: Any, cfg: Any) -> None:  # noqa: C901 - one long checklist, on purpose
    if not isinstance(state, dict) or not isinstance(state.get("meta"), dict):
        _fail("meta", "missing or not an object")
    meta = state["meta"]
    n = int(cfg.n_prototypes)
    for key in ("dims", "partition", "pending", "events", "next_ids"):
        if key not in meta:
            _fail(key, "missing")
    # -- meta scalars ---------------------------------------------------------------
    dims = meta.get("dims")
    if dims is not None:
        if not (isinstance(dims, list | tuple) and len(dims) == 2 and all(
                isinstance(d, int) and not isinstance(d, bool) and 1 <= d <= 1024 for d in dims)):
            _fail("dims", "expected two integers in 1..1024")
        extra = len(cfg.change_channels)  # the declared channels' changes join the sensor
        dim = int(dims[0]) + int(dims[1]) + extra
    else:
        dim = None
    n_samples = _int(meta, "n_samples")
    n_trans = _int(meta, "n_transitions")
    _int(meta, "n_duplicates", 0, n_samples)
    if n_trans > n_samples:  # type: ignore[operator]
        _fail("n_transitions", f"{n_trans} > n_samples {n_samples}")
    _int(meta, "last_state", -1, n * int(cfg.commands) - 1)
    _int(meta, "version")
    _int(meta, "next_trigger")
    _float(meta, "p_dup", 0.0, 1.0)
    _int(meta, "interval", 1, MAX_COUNT)
    _float(meta, "cusum")
    _float(meta, "expect")
    _int(meta, "change_at", -1, n_trans)
    if "last_change" in meta:  # absent in snapshots from before it was kept
        _int(meta, "last_change", -1, n_trans)
    if "recall_at" in meta:  # absent in snapshots from before the memory's look
        _int(meta, "recall_at", -1, MAX_COUNT)
    events = meta.get("events")
    if not isinstance(events, list) or len(events) > MAX_EVENTS or not all(
            isinstance(e, dict) for e in events):
        _fail("events", f"expected a list of at most {MAX_EVENTS} objects")
    next_ids = meta.get("next_ids")
    if not isinstance(next_ids, list) or len(next_ids) != cfg.n_levels:
        _fail("next_ids", f"expected a list of {cfg.n_levels} integers")
    for i in range(len(next_ids)):
        _int({f"next_ids[{i}]": next_ids[i]}, f"next_ids[{i}]")
    # -- prototypes -----------------------------------------------------------------
    u = int(cfg.commands)  # state rows per sensor state (1: motor is a position)
    r = n * u
    buf_dim = dim  # samples hold motor and sensor columns
    if "protos.centers" in state:
        sensor_dim = (None if dim is None or u == 1
                      else int(dims[1]) + len(cfg.change_channels))  # type: ignore[index]
        d = _check_protos(state, "protos", n, dim if u == 1 else sensor_dim)
        if u > 1:
            _check_protos(state, "protos.cmd", u,
                          None if dim is None else int(dims[0]))  # type: ignore[index]
        dim = d  # the space signatures live in
    elif n_samples and n_samples >= cfg.warmup:  # type: ignore[operator]
        _fail("protos.centers", "missing after the warm-up")
    # -- buffers ----------------------------------------------------------------------
    for name in ("warm", "block_x"):
        a = _arr(state, name, "f", 2)
        if a.size and buf_dim is not None and a.shape[1] != buf_dim:
            _fail(name, f"dimension {a.shape[1]}, expected {buf_dim}")
        if a.size and a.shape[1] > 2048:
            _fail(name, "dimension beyond 2048")
    rates = state.get("last_rates")
    if rates is not None and rates.size:
        _arr(state, "last_rates", "f", 1, (len(cfg.change_channels),))
    warm = state["warm"]
    if warm.size and len(warm) > cfg.warmup:
        _fail("warm", f"{len(warm)} rows > warmup {cfg.warmup}")
    bx = state["block_x"]
    bs = _arr(state, "block_s", "i", 1)
    if len(bs) != (len(bx) if bx.size else 0):
        _fail("block_s", f"{len(bs)} entries for {len(bx) if bx.size else 0} block rows")
    if bx.size and len(bx) > cfg.block:
        _fail("block_x", f"{len(bx)} rows > block {cfg.block}")
    _range("block_s", bs, 0, r)
    # -- window -----------------------------------------------------------------------
    ws = _arr(state, "window.states", "i", 1)
    if len(ws) > cfg.window + 1:
        _fail("window.states", f"{len(ws)} entries > window + 1 = {cfg.window + 1}")
    _range("window.states", ws, 0, r)
    wl = _arr(state, "window.labels", "i", 1, (len(ws),))
    if "window.points" in state:  # the samples behind the states (absent in older ones)
        if not cfg.rereads:
            _fail("window.points", "present, but the config's reread_window is off")
        _arr(state, "window.points", "f", 2, (len(ws), buf_dim))
    wt = state.get("window.total")
    if not isinstance(wt, np.ndarray) or wt.shape != () or wt.dtype.kind not in "iu":
        _fail("window.total", "expected an integer scalar")
    if not len(ws) <= int(wt) <= MAX_COUNT:
        _fail("window.total", f"{int(wt)} below the {len(ws)} states held")
    # -- tables -----------------------------------------------------------------------
    level_ids = []
    for i in range(cfg.n_levels):
        ids = _arr(state, f"level{i}.ids", "i", 1)
        _range(f"level{i}.ids", ids, 0, int(next_ids[i]))
        if len(np.unique(ids)) != len(ids):
            _fail(f"level{i}.ids", "duplicate ids")
        level_ids.append(ids)
    _range("window.labels", wl, -1, max(int(next_ids[0]), 1))
    # -- context memory and signatures --------------------------------------------------
    for name in ("memory", "signatures"):
        ids = _arr(state, f"{name}.ids", "i", 1)
        m = len(ids)
        pts = _arr(state, f"{name}.points", "f", 3, (m, None, None))
        if pts.shape[1] > N_POINTS_MAX:
            _fail(f"{name}.points", f"{pts.shape[1]} points per signature > {N_POINTS_MAX}")
        if m and dim is not None and pts.shape[2] != dim:
            _fail(f"{name}.points", f"dimension {pts.shape[2]}, expected {dim}")
        w = _arr(state, f"{name}.weights", "f", 2, (m, pts.shape[1]))
        _range(f"{name}.weights", w, 0, float(MAX_COUNT))
        for extra in _memory_keys() - {"ids", "points", "weights"}:  # e.g. mass: per row
            if extra in NEWER_MEMORY_KEYS and f"{name}.{extra}" not in state:
                continue  # a snapshot from before it: loaded with its default
            _range(f"{name}.{extra}", _arr(state, f"{name}.{extra}", "f", 1, (m,)), 0,
                   float(MAX_COUNT))
        _range(f"{name}.ids", ids, 0, max(int(next_ids[0]), 1))
        if len(np.unique(ids)) != m:
            _fail(f"{name}.ids", "duplicate ids")
    if len(state["memory.ids"]) > cfg.memory:
        _fail("memory.ids", f"{len(state['memory.ids'])} contexts > memory {cfg.memory}")
    # -- partition ---------------------------------------------------------------------
    pm = meta.get("partition")
    alpha = _arr(state, "alpha", "f", 1)
    _prob("alpha", alpha, 0)
    if pm is None:
        if "marginal" in state:
            _range("marginal", _arr(state, "marginal", "f", 2, (r, n)), 0, float(MAX_COUNT))
        if alpha.size:
            _fail("alpha", f"{alpha.size} entries but no partition")
    else:
        if not isinstance(pm, dict):
            _fail("partition", "expected an object")
        trans = _arr(state, "part.trans", "f", 3, (r, n, None))
        k = trans.shape[2]
        if not 1 <= k <= max(cfg.k_max, 1) * 8:
            _fail("part.trans", f"{k} contexts")
        _prob("part.trans", trans, 1)
        _prob("part.entry", _arr(state, "part.entry", "f", 2, (n, k)), 0)
        _prob("part.weights", _arr(state, "part.weights", "f", 1, (k,)), 0)
        if "part.follow" in state:  # older snapshots and follow_mix null: none
            _prob("part.follow", _arr(state, "part.follow", "f", 2, (k, k)), 1)
            _range("part.near", _arr(state, "part.near", "i", 2, (n, None)), 0, n)
        if "part.landing" in state:  # older snapshots and switch_landing 0: none
            _prob("part.landing", _arr(state, "part.landing", "f", 2, (r, n)), 1)
            if "part.near" not in state:  # the jumps it lands at are told by the neighbours
                _fail("part.landing", "a switch landing without part.near")
        if len(alpha) != k:
            _fail("alpha", f"{len(alpha)} entries for {k} contexts")
        if len(level_ids[0]) != k:
            _fail("level0.ids", f"{len(level_ids[0])} ids for {k} contexts")
        _float(pm, "switch", 0.0, 1.0)
        if not isinstance(pm.get("info"), dict):
            _fail("partition.info", "expected an object")
        n_maps = _int(pm, "n_maps", 0, cfg.n_levels - 1)
        _range("part.labels", _arr(state, "part.labels", "i", 1), 0, k)
        if len(state["part.labels"]) > cfg.window + 1:
            _fail("part.labels", "longer than the window")
        width = k
        for i in range(n_maps):  # type: ignore[arg-type]
            g = _arr(state, f"part.map{i}", "i", 1, (width,))
            below = len(level_ids[i + 1])
            _range(f"part.map{i}", g, 0, below)
            width = below
        if "part.emb.values" in state:
            vals = _arr(state, "part.emb.values", "f", 1)
            nodes = _arr(state, "part.emb.nodes", "i", 1)
            _arr(state, "part.emb.vectors", "f", 2, (len(nodes), len(vals)))
            n_nodes = _int(meta, "emb_n_nodes", 0, n * n)
            _range("part.emb.nodes", nodes, 0, max(n_nodes, 1))  # type: ignore[arg-type]
        if "part.node_labels" in state:
            _range("part.node_labels", _arr(state, "part.node_labels", "i", 1), -1, k)
    # -- a pending re-clustering --------------------------------------------------------
    pend = meta.get("pending")
    if pend is not None:
        if not isinstance(pend, dict):
            _fail("pending", "expected an object")
        trig = _int(pend, "trigger", 0, n_trans)
        _int(pend, "apply_at", trig, MAX_COUNT)
        _int(pend, "k_hint", 1, max(cfg.k_max, 1) * 8, none=True)
        _int(pend, "recent", 0, MAX_COUNT, none=True)
        for flag in ("steady", "narrow"):
            if not isinstance(pend.get(flag, False), bool):
                _fail(f"pending.{flag}", "expected true or false")
        ps = _arr(state, "pending.states", "i", 1)
        if len(ps) > cfg.window + 1:
            _fail("pending.states", "longer than the window")
        _range("pending.states", ps, 0, r)
        _range("pending.labels", _arr(state, "pending.labels", "i", 1, (max(len(ps) - 1, 0),)),
               -1, max(int(next_ids[0]), 1))
        if "pending.neighbours" in state:
            nb = _arr(state, "pending.neighbours", "i", 2, (n, None))
            _range("pending.neighbours", nb, 0, n)
        if "pending.motor" in state:  # the prototypes' motor coordinates at the trigger
            _arr(state, "pending.motor", "f", 2, (n, None))
        if "pending.seeds" in state:  # the memory's guess for the transitions since a change
            seeds = _arr(state, "pending.seeds", "i", 1)
            if len(seeds) > (pend.get("recent") or 0):
                _fail("pending.seeds", "more than the transitions since the change")
            _range("pending.seeds", seeds, -1, max(cfg.memory, 1))


def _check_protos(state: dict[str, Any], prefix: str, n: int, dim: int | None) -> int:
    """One prototype set (centers, counts, usage, scale statistics, growth); returns its
    dimension."""
    c = _arr(state, f"{prefix}.centers", "f", 2, (n, dim))
    d = c.shape[1]
    if dim is None and not 1 <= d <= 2048:
        _fail(f"{prefix}.centers", f"dimension {d} outside 1..2048")
    for k in ("counts", "usage"):
        _range(f"{prefix}.{k}", _arr(state, f"{prefix}.{k}", "f", 1, (n,)), 0, float(MAX_COUNT))
    for k in ("unseen", "since"):  # absent in older snapshots
        if f"{prefix}.{k}" in state:
            _range(f"{prefix}.{k}", _arr(state, f"{prefix}.{k}", "f", 1, (n,)), 0, MAX_FLOAT)
    stat = _arr(state, f"{prefix}.stat", "f", 1, (2 * d + 1,))
    moments = [("stat", stat[0], stat[1 : 1 + d], stat[1 + d :])]
    if f"{prefix}.stat_raw" in state:  # the robust scale's (scaling.py); optional together
        raw = _arr(state, f"{prefix}.stat_raw", "f", 1, (2 * d + 1,))
        kept = _arr(state, f"{prefix}.stat_kept", "f", 1, (3 * d,)).reshape(3, d)
        if raw[0] != stat[0] or (kept[0] > stat[0] * (1 + 1e-9)).any():
            _fail(f"{prefix}.stat_kept", f"counts inconsistent with {prefix}.stat")
        moments += [("stat_raw", raw[0], raw[1 : 1 + d], raw[1 + d :])]
        moments += [("stat_kept", np.maximum(kept[0], 1e-300), kept[1], kept[2])]
    for key, cnt, tot, sq in moments:
        if not (np.asarray(cnt) > 0).all() or (key != "stat_kept" and not cnt >= 1) or (
                sq < 0).any() or (sq / cnt - (tot / cnt) ** 2 < -1e-6 * (1 + sq / cnt)).any():
            _fail(f"{prefix}.{key}", "not a count, sums and sums of squares of samples")
    cnt, tot, sq = stat[0], stat[1 : 1 + d], stat[1 + d :]
    mean = tot / cnt
    std = np.sqrt(np.maximum(sq / cnt - mean * mean, 0.0))
    if (np.abs(c - mean) > 1e4 * np.maximum(std, 1e-6)).any():
        _fail(f"{prefix}.stat", f"inconsistent with {prefix}.centers (centers far outside "
              "the spread of the samples)")
    g = _arr(state, f"{prefix}.growth", "f", 1, (2,))
    if not g[0] > 0 or g[1] < 0 or g[1] != int(g[1]):
        _fail(f"{prefix}.growth", "expected a typical distance > 0 and a count >= 0")
    if f"{prefix}.reach" in state:  # absent in older snapshots (then the typical distance)
        r = _arr(state, f"{prefix}.reach", "f", 1, (1,))
        if not 0 < r[0] < MAX_FLOAT:
            _fail(f"{prefix}.reach", "expected a distance > 0")
    return d
