"""The columns behind the rerun views, computed from buffered batches in one vectorized pass.

Why separate from the sink: the sink runs on the learner's processing thread, so per-batch
work must be a list append; everything else (decimation, colours, the sample trail, wall and
beam geometry, splitting the posterior by context) happens here, once per flush, on
concatenated arrays. Pure numpy, no rerun: it is testable and cheap to import.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["context_colors", "Column", "AgentBuffer", "WALL_HALF_LENGTH"]

_PALETTE = np.array(
    [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189],
     [140, 86, 75], [227, 119, 194], [188, 189, 34], [23, 190, 207], [174, 199, 232],
     [255, 187, 120], [152, 223, 138], [255, 152, 150], [197, 176, 213], [196, 156, 148],
     [247, 182, 210], [219, 219, 141], [158, 218, 229], [57, 59, 121], [132, 60, 57]],
    dtype=np.uint8,
)
WALL_HALF_LENGTH = 4.0


def context_colors(ids: Any) -> np.ndarray:
    """(n, 3) uint8 colours for context ids; -1 (unknown) is grey."""
    ids = np.asarray(ids, dtype=np.int64).reshape(-1)
    out = _PALETTE[np.mod(ids, len(_PALETTE))]
    out[ids < 0] = 128
    return out


@dataclass
class Column:
    """Rows for one entity: ``kind`` is ``scalars`` (values), ``points`` (positions, colors,
    lengths per row) or ``strips`` (one 2-point line strip per row)."""

    kind: str
    seq: np.ndarray
    t: np.ndarray
    data: dict[str, np.ndarray] = field(default_factory=dict)


def _cat(parts: list[np.ndarray], width: int | None = None) -> np.ndarray:
    if width is None:
        return np.concatenate(parts)
    return np.concatenate([
        p if p.shape[1] == width else np.pad(p, ((0, 0), (0, width - p.shape[1])),
                                             constant_values=-1)
        for p in parts
    ])


def _segment(c: np.ndarray, d: np.ndarray, phi: np.ndarray) -> np.ndarray:
    n = np.stack([np.cos(phi), np.sin(phi)], 1)
    tang = np.stack([-np.sin(phi), np.cos(phi)], 1)
    mid = d[:, None] * n
    return np.stack([mid - c * tang, mid + c * tang], 1)


class AgentBuffer:
    """Everything one agent logged since the last flush, plus what must carry over (the
    sample trail, the seq -> time clock)."""

    def __init__(self, every: int, frame_every: int, trail: int) -> None:
        self.every, self.frame_every = every, frame_every
        self.trail_points = max(1, trail // every)
        self.batches: list[tuple[Any, Any]] = []
        self.truths: list[Any] = []
        self.clock: tuple[int, float, float] | None = None  # (seq0, t0, dt)
        self.dm = 1
        self._carry_seq = np.zeros(0, dtype=np.int64)
        self._carry_xy = np.zeros((0, 2))
        self._carry_rgb = np.zeros((0, 3), dtype=np.uint8)
        self._last: tuple[int, float] | None = None

    def last_time(self) -> tuple[int, float] | None:
        """(seq, t) of the newest sample seen, if any (pending or already drained)."""
        if self.batches:
            b = self.batches[-1][0]
            return int(b.seq[-1]), float(b.t[-1])
        return self._last

    def time_of(self, seq: np.ndarray) -> np.ndarray:
        """Sim time of seqs (truth messages carry none): linear in seq from the samples."""
        if self.clock is None:
            return np.full(len(seq), np.nan)
        s0, t0, dt = self.clock
        return t0 + (seq - s0) * dt

    def drain(self) -> dict[str, Column]:
        """Columns keyed by entity sub-path (``posterior/ctx3``, ``samples`` ...); empties
        the buffer."""
        out: dict[str, Column] = {}
        batches, self.batches = self.batches, []
        truths, self.truths = self.truths, []
        if batches:
            self._samples(batches, out)
        if truths:
            self._truth(truths, out)
        return out

    def _samples(self, batches: list[tuple[Any, Any]], out: dict[str, Column]) -> None:
        b0 = batches[0][0]
        self.dm = b0.motor.shape[1]
        seq = _cat([np.asarray(b.seq, dtype=np.int64) for b, _ in batches])
        t = _cat([np.asarray(b.t, dtype=np.float64) for b, _ in batches])
        self._last = (int(seq[-1]), float(t[-1]))
        if self.clock is None and len(seq) > 1 and seq[-1] > seq[0]:
            self.clock = (int(seq[0]), float(t[0]), (t[-1] - t[0]) / float(seq[-1] - seq[0]))
        motor = _cat([np.asarray(b.motor)[:, 0] for b, _ in batches])
        sensor = _cat([np.asarray(b.sensor)[:, 0] for b, _ in batches])
        ctxs = [np.asarray(e.contexts, dtype=np.int64).reshape(len(b), -1) for b, e in batches]
        ctx = _cat(ctxs, max(c.shape[1] for c in ctxs))
        sel = np.flatnonzero(seq % self.every == 0)
        s, ts = seq[sel], t[sel]
        for lev in range(ctx.shape[1]):
            out[f"level{lev + 1}"] = Column("scalars", s, ts, {"scalars": ctx[sel, lev] * 1.0})
        surprise = _cat([np.asarray(e.surprise, dtype=np.float64) for _, e in batches])
        out["surprise"] = Column("scalars", s, ts, {"scalars": surprise[sel]})
        self._posterior(batches, seq, t, sel, out)
        # sample trail: the last trail_points decimated samples at every frame step
        xy = np.concatenate([self._carry_xy, np.column_stack([motor[sel], sensor[sel]])])
        rgb = np.concatenate([self._carry_rgb, context_colors(ctx[sel, 0])])
        dseq = np.concatenate([self._carry_seq, s])
        fsel = np.flatnonzero(seq % self.frame_every == 0)
        if len(fsel):
            ends = np.searchsorted(dseq, seq[fsel], side="right")
            starts = np.maximum(ends - self.trail_points, 0)
            lengths = ends - starts
            idx = np.concatenate([np.arange(a, e) for a, e in zip(starts, ends, strict=True)])
            out["samples"] = Column("points", seq[fsel], t[fsel],
                                    {"positions": xy[idx], "colors": rgb[idx], "lengths": lengths})
            theta, rho = motor[fsel], np.clip(sensor[fsel], 0.0, 10.0)
            tips = np.stack([rho * np.cos(theta), rho * np.sin(theta)], 1)
            out["beam"] = Column("strips", seq[fsel], t[fsel],
                                 {"strips": np.stack([np.zeros_like(tips), tips], 1)})
        keep = slice(max(0, len(dseq) - self.trail_points), None)
        self._carry_seq, self._carry_xy, self._carry_rgb = dseq[keep], xy[keep], rgb[keep]

    def _posterior(self, batches: list[tuple[Any, Any]], seq: np.ndarray, t: np.ndarray,
                   sel: np.ndarray, out: dict[str, Column]) -> None:
        """Split the kept rows (``sel``) of the posterior by context id. Only those rows are
        gathered, batch by batch; consecutive batches with the same id set form one run."""
        offsets = np.cumsum([0] + [len(b) for b, _ in batches])
        cuts = np.searchsorted(sel, offsets)
        keys = [np.asarray(e.context_ids, dtype=np.int64).tobytes() for _, e in batches]
        rows: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
        i = 0
        while i < len(batches):
            j = i + 1
            while j < len(batches) and keys[j] == keys[i]:
                j += 1
            ids = np.frombuffer(keys[i], dtype=np.int64)
            at = sel[cuts[i]:cuts[j]]
            if len(at) and len(ids):
                post = np.concatenate([
                    np.asarray(e.posterior, dtype=np.float64).reshape(len(b), len(ids))[
                        sel[cuts[k]:cuts[k + 1]] - offsets[k]]
                    for k, (b, e) in enumerate(batches[i:j], start=i)
                ])
                for col, cid in enumerate(ids.tolist()):
                    rows.setdefault(cid, []).append((at, post[:, col]))
            i = j
        for cid, parts in rows.items():
            at = np.concatenate([p[0] for p in parts])
            out[f"posterior/ctx{cid}"] = Column(
                "scalars", seq[at], t[at], {"scalars": np.concatenate([p[1] for p in parts])}
            )

    def _truth(self, truths: list[Any], out: dict[str, Column]) -> None:
        seq = _cat([np.asarray(x.seq, dtype=np.int64) for x in truths])
        cfg = _cat([np.asarray(x.config, dtype=np.int64) for x in truths])
        d = _cat([np.asarray(x.d, dtype=np.float64) for x in truths])
        phi = _cat([np.asarray(x.phi, dtype=np.float64) for x in truths])
        f = np.flatnonzero(seq % self.frame_every == 0)
        if len(f):
            out["wall"] = Column("strips", seq[f], self.time_of(seq[f]),
                                 {"strips": _segment(WALL_HALF_LENGTH, d[f], phi[f])})
        sel = np.flatnonzero((seq % self.every == 0) & (cfg >= 0))
        if len(sel):
            out["truth"] = Column("scalars", seq[sel], self.time_of(seq[sel]),
                                  {"scalars": cfg[sel] * 1.0})
