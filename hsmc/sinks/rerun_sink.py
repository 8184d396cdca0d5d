"""Live and offline inspection in the rerun viewer: the paper's figures, as the run goes.

One recording per run (``recording_id`` = run id) with a default blueprint (also saved as a
``.rbl`` beside the ``.rrd``), timelines ``step`` (sample seq) and ``sim_time`` (seconds).
Entity paths are ``<view>/<agent>/...`` so the fixed blueprint serves any agent set:

* ``world/<agent>`` -- wall (from truth), laser beam (from the samples), robot at the origin;
* ``sensorimotor/<agent>`` -- a trail of recent samples and the prototypes, as 2-D points
  (first motor dim, first sensor dim) coloured by their level-1 context;
* ``spectral/<agent>`` -- the 3-D spectral embedding of the level-1 graph at each re-clustering;
* ``transitions/<agent>`` -- log(1 + windowed transition counts), rows/columns permuted by
  context, so contexts show as diagonal blocks;
* ``tracking/...`` -- posterior per active context, MAP context per level, true configuration,
  surprise in bits;
* ``events/<agent>`` -- a text log of re-clusterings, context births/deaths, dropped input.

Why decimation: rerun's cost is per logged row (about 1 us per row and column with
``send_columns``), while the learner spends a few us per sample. So per-sample series keep
one sample in ``every`` (seq % every == 0, independent of batching), the sample trail and the
world are redrawn every ``frame_every`` steps, and everything is buffered and sent in column
batches at most once per ``flush_seconds``. ``docs/recording.md`` has the measured overhead.
"""

from __future__ import annotations

import logging
import os
import time
import uuid
from collections import defaultdict, deque
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..core.learner import Estimate, Learner
    from ..types import SampleBatch, TruthBatch

__all__ = ["RerunSink", "context_colors", "make_blueprint"]

log = logging.getLogger(__name__)

_PALETTE = np.array(
    [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189],
     [140, 86, 75], [227, 119, 194], [188, 189, 34], [23, 190, 207], [174, 199, 232],
     [255, 187, 120], [152, 223, 138], [255, 152, 150], [197, 176, 213], [196, 156, 148],
     [247, 182, 210], [219, 219, 141], [158, 218, 229], [57, 59, 121], [132, 60, 57]],
    dtype=np.uint8,
)
_GREY = np.array([128, 128, 128], dtype=np.uint8)
WALL_HALF_LENGTH = 4.0


def context_colors(ids: np.ndarray) -> np.ndarray:
    """(n, 3) uint8 colours for context ids; -1 (unknown) is grey."""
    ids = np.asarray(ids, dtype=np.int64).reshape(-1)
    out = _PALETTE[np.mod(ids, len(_PALETTE))]
    out[ids < 0] = _GREY
    return out


def make_blueprint(trail: int = 1000) -> Any:
    """The default layout: world, sensorimotor, spectral and transition views on top, the
    tracking plots below, the event log at the bottom."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial2DView(origin="/world", name="world (truth)"),
                rrb.Spatial2DView(origin="/sensorimotor", name="sensorimotor space"),
                rrb.Spatial3DView(origin="/spectral", name="spectral space (level 1)"),
                rrb.TensorView(
                    origin="/transitions", name="transition matrix (permuted)",
                    scalar_mapping=rrb.TensorScalarMapping(colormap="viridis"),
                ),
            ),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin="/tracking/posterior", name="posterior per context"),
                rrb.TimeSeriesView(origin="/tracking/contexts", name="MAP context / truth"),
                rrb.TimeSeriesView(origin="/tracking/surprise", name="surprise (bits)"),
            ),
            rrb.TextLogView(origin="/events", name="events"),
            row_shares=[3, 2, 1],
        ),
        collapse_panels=True,
    )


class _Cols:
    """Column buffers for one entity path: time indexes plus one array per field."""

    def __init__(self) -> None:
        self.seq: list[np.ndarray] = []
        self.t: list[np.ndarray] = []
        self.vals: dict[str, list[np.ndarray]] = defaultdict(list)
        self.rows = 0
        self.agent = ""

    def add(self, seq: np.ndarray, t: np.ndarray, **vals: np.ndarray) -> None:
        self.seq.append(np.asarray(seq, dtype=np.int64))
        self.t.append(np.asarray(t, dtype=np.float64))
        for k, v in vals.items():
            self.vals[k].append(np.asarray(v))
        self.rows += len(seq)


class _Agent:
    def __init__(self, trail: int) -> None:
        self.trail_xy: deque[np.ndarray] = deque()
        self.trail_rgb: deque[np.ndarray] = deque()
        self.trail_len = 0
        self.trail_max = trail
        self.last_seq = 0
        self.last_t = 0.0
        self.dm = 1
        self.clock: tuple[int, float, float] | None = None  # (seq0, t0, dt): t of a seq
        self.named: set[str] = set()


class RerunSink:
    """A :class:`~hsmc.sinks.base.Sink` logging a run to a ``.rrd`` file and/or a viewer.

    ``every``: keep one per-sample series point in ``every`` samples; ``frame_every``: redraw
    world and sample trail every so many steps; ``trail``: samples in the trail.
    """

    def __init__(
        self,
        path: str | None = None,
        connect: str | None = None,
        *,
        app_id: str = "hsmc",
        run_id: str | None = None,
        every: int = 10,
        frame_every: int = 100,
        trail: int = 1000,
        flush_seconds: float = 1.0,
    ) -> None:
        import rerun as rr

        if path is None and connect is None:
            raise ValueError("RerunSink needs a path, a viewer URL, or both")
        self._rr = rr
        self.app_id = app_id.replace(".", "_") or "hsmc"
        self.run_id = run_id or uuid.uuid4().hex[:12]
        self.every, self.frame_every = max(1, int(every)), max(1, int(frame_every))
        self.trail, self.flush_seconds = int(trail), float(flush_seconds)
        self.path = path
        self.rec = rr.RecordingStream(self.app_id, recording_id=self.run_id)
        blueprint = make_blueprint(self.trail)
        sinks = []
        if path is not None:
            sinks.append(rr.FileSink(path))
            blueprint.save(self.app_id, os.path.splitext(path)[0] + ".rbl")
        if connect is not None:
            sinks.append(rr.GrpcSink(connect))
        self.rec.set_sinks(*sinks, default_blueprint=blueprint)
        self.rec.send_recording_name(f"hsmc run {self.run_id}")
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Y_UP, static=True)
        self._agents: dict[str, _Agent] = {}
        self._cols: dict[str, _Cols] = defaultdict(_Cols)
        self._frames: dict[str, _Cols] = defaultdict(_Cols)  # Points2D trails / beam strips
        self._last_flush = time.monotonic()
        self._closed = False

    # -- helpers -------------------------------------------------------------------------
    def _agent(self, agent: str) -> _Agent:
        a = self._agents.get(agent)
        if a is None:
            a = self._agents[agent] = _Agent(self.trail)
            self.rec.log(f"world/{agent}/robot", self._rr.Points2D([[0.0, 0.0]], radii=0.08,
                         colors=[[40, 40, 40]]), static=True)
        return a

    def _series(self, path: str, a: _Agent, name: str, points: bool = False) -> None:
        if path in a.named:
            return
        a.named.add(path)
        style = self._rr.SeriesPoints(names=name, marker_sizes=2.0) if points else \
            self._rr.SeriesLines(names=name)
        self.rec.log(path, style, static=True)

    def _set_time(self, a: _Agent) -> None:
        self.rec.set_time("step", sequence=int(a.last_seq))
        self.rec.set_time("sim_time", duration=float(a.last_t))

    # -- Sink ----------------------------------------------------------------------------
    def on_samples(self, agent: str, batch: SampleBatch, payload: bytes, encoding: str) -> None:
        """Samples are drawn from ``on_estimates`` (they need the context colour)."""

    def on_truth(self, agent: str, truth: TruthBatch, payload: bytes, encoding: str) -> None:  # noqa: D102
        a = self._agent(agent)
        sel = np.flatnonzero(np.asarray(truth.seq) % self.frame_every == 0)
        if len(sel):
            seq, d, phi = truth.seq[sel], truth.d[sel], truth.phi[sel]
            n = np.stack([np.cos(phi), np.sin(phi)], 1)
            tang = np.stack([-np.sin(phi), np.cos(phi)], 1)
            c = d[:, None] * n
            strips = np.stack([c - WALL_HALF_LENGTH * tang, c + WALL_HALF_LENGTH * tang], 1)
            self._buf(self._frames, f"world/{agent}/wall", agent).add(
                seq, seq * np.nan, strips=strips
            )
        sel = np.flatnonzero(np.asarray(truth.seq) % self.every == 0)
        if len(sel) and np.any(truth.config[sel] >= 0):
            p = f"tracking/contexts/{agent}/truth"
            self._series(p, a, f"{agent} true config")
            self._buf(self._cols, p, agent).add(truth.seq[sel], truth.seq[sel] * np.nan,
                              scalars=truth.config[sel].astype(np.float64))
        self._maybe_flush()

    def on_estimates(  # noqa: D102
        self, agent: str, batch: SampleBatch, est: Estimate, payload: bytes, encoding: str
    ) -> None:
        a = self._agent(agent)
        seq = np.asarray(batch.seq)
        if not len(seq):
            return
        a.last_seq, a.last_t = int(seq[-1]), float(batch.t[-1])
        a.dm = batch.motor.shape[1]
        if a.clock is None and len(seq) > 1 and seq[-1] > seq[0]:
            dt = (float(batch.t[-1]) - float(batch.t[0])) / float(seq[-1] - seq[0])
            a.clock = (int(seq[0]), float(batch.t[0]), dt)
        ctx = np.asarray(est.contexts).reshape(len(seq), -1)
        sel = np.flatnonzero(seq % self.every == 0)
        if len(sel):
            s, t = seq[sel], np.asarray(batch.t)[sel]
            xy = np.column_stack([batch.motor[sel, 0], batch.sensor[sel, 0]])
            a.trail_xy.append(xy)
            a.trail_rgb.append(context_colors(ctx[sel, 0]))
            a.trail_len += len(sel)
            while a.trail_len - len(a.trail_xy[0]) >= a.trail_max // self.every:
                a.trail_len -= len(a.trail_xy.popleft())
                a.trail_rgb.popleft()
            ids = np.asarray(est.context_ids)
            post = np.asarray(est.posterior).reshape(len(seq), len(ids))[sel]
            for j, cid in enumerate(ids):
                p = f"tracking/posterior/{agent}/ctx{int(cid)}"
                self._series(p, a, f"{agent} context {int(cid)}")
                self._cols[p].add(s, t, scalars=post[:, j])
            for lev in range(ctx.shape[1]):
                p = f"tracking/contexts/{agent}/level{lev + 1}"
                self._series(p, a, f"{agent} MAP level {lev + 1}", points=True)
                self._cols[p].add(s, t, scalars=ctx[sel, lev].astype(np.float64))
            p = f"tracking/surprise/{agent}"
            self._series(p, a, f"{agent} surprise")
            self._cols[p].add(s, t, scalars=np.asarray(est.surprise)[sel])
        fsel = np.flatnonzero(seq % self.frame_every == 0)
        if len(fsel) and a.trail_xy:
            xy, rgb = np.concatenate(a.trail_xy), np.concatenate(a.trail_rgb)
            k = fsel[-1]  # one trail frame per batch at most
            self._frames[f"sensorimotor/{agent}/samples"].add(
                seq[k:k + 1], np.asarray(batch.t)[k:k + 1], positions=xy, colors=rgb,
                lengths=np.array([len(xy)]),
            )
            theta = batch.motor[fsel, 0]
            rho = np.clip(batch.sensor[fsel, 0], 0.0, 10.0)
            tips = np.stack([rho * np.cos(theta), rho * np.sin(theta)], 1)
            strips = np.stack([np.zeros_like(tips), tips], 1)
            self._frames[f"world/{agent}/beam"].add(seq[fsel], np.asarray(batch.t)[fsel],
                                                    strips=strips)
        self._maybe_flush()

    def on_event(self, agent: str, event: dict[str, Any]) -> None:  # noqa: D102
        rr = self._rr
        a = self._agent(agent)
        kind = str(event.get("kind", "event"))
        level = "WARN" if any(w in kind for w in ("drop", "malformed", "reject", "gap")) \
            else "INFO"
        text = f"{kind}: " + ", ".join(f"{k}={v}" for k, v in event.items() if k != "kind")
        self._set_time(a)
        self.rec.log(f"events/{agent}", rr.TextLog(text, level=level))

    def on_recluster(self, agent: str, learner: Learner) -> None:  # noqa: D102
        rr = self._rr
        a = self._agent(agent)
        try:
            info = learner.inspect()
        except Exception as exc:  # inspection must never stop the service
            log.warning("learner.inspect() failed: %s", exc)
            return
        self._set_time(a)
        protos = np.asarray(info.get("prototypes", np.zeros((0, 2))), dtype=np.float64)
        if protos.ndim == 2 and protos.shape[0] and protos.shape[1] > a.dm:
            pc = np.asarray(info.get("prototype_context", np.full(len(protos), -1)))
            self.rec.log(f"sensorimotor/{agent}/prototypes", rr.Points2D(
                protos[:, [0, a.dm]], colors=context_colors(pc), radii=0.03))
        emb = np.asarray(info.get("embedding", np.zeros((0, 3))), dtype=np.float64)
        if emb.ndim == 2 and emb.shape[0]:
            emb = np.pad(emb[:, :3], ((0, 0), (0, max(0, 3 - emb.shape[1]))))
            scale = np.abs(emb).max() or 1.0
            ec = np.asarray(info.get("embedding_context", np.full(len(emb), -1)))
            self.rec.log(f"spectral/{agent}", rr.Points3D(
                emb / scale, colors=context_colors(ec), radii=0.01))
        tm = np.asarray(info.get("transition_matrix", np.zeros((0, 0))), dtype=np.float64)
        if tm.ndim == 2 and tm.shape[0] and tm.shape[0] == tm.shape[1]:
            order = np.asarray(info.get("order", np.arange(len(tm))), dtype=np.int64)
            if sorted(order.tolist()) != list(range(len(tm))):
                order = np.arange(len(tm))
            heat = np.log1p(np.maximum(tm[np.ix_(order, order)], 0.0)).astype(np.float32)
            self.rec.log(f"transitions/{agent}", rr.Tensor(heat, dim_names=["from", "to"]))
        self._flush()

    # -- batching ------------------------------------------------------------------------
    def _maybe_flush(self) -> None:
        if time.monotonic() - self._last_flush >= self.flush_seconds:
            self._flush()

    def _buf(self, bufs: dict[str, _Cols], path: str, agent: str) -> _Cols:
        c = bufs[path]
        c.agent = agent
        return c

    def _indexes(self, c: _Cols) -> list[Any]:
        rr = self._rr
        seq = np.concatenate(c.seq)
        idx = [rr.TimeColumn("step", sequence=seq)]
        t = np.concatenate(c.t)
        a = self._agents.get(c.agent)
        bad = ~np.isfinite(t)
        if bad.any() and a is not None and a.clock is not None:  # truth has no time stamps
            seq0, t0, dt = a.clock
            t[bad] = t0 + (seq[bad] - seq0) * dt
        if np.all(np.isfinite(t)):
            idx.append(rr.TimeColumn("sim_time", duration=t))
        return idx

    def _flush(self) -> None:
        rr = self._rr
        self._last_flush = time.monotonic()
        cols, self._cols = self._cols, defaultdict(_Cols)
        for path, c in cols.items():
            if c.rows:
                rr.send_columns(path, indexes=self._indexes(c), recording=self.rec,
                                columns=rr.Scalars.columns(scalars=np.concatenate(c.vals["scalars"])))
        frames, self._frames = self._frames, defaultdict(_Cols)
        for path, c in frames.items():
            if not c.rows:
                continue
            if "strips" in c.vals:
                strips = np.concatenate(c.vals["strips"])
                ones = np.ones(len(strips), dtype=np.int64)
                columns = rr.LineStrips2D.columns(strips=strips).partition(ones)
            else:
                columns = rr.Points2D.columns(
                    positions=np.concatenate(c.vals["positions"]),
                    colors=np.concatenate(c.vals["colors"]),
                ).partition(np.concatenate(c.vals["lengths"]))
            rr.send_columns(path, indexes=self._indexes(c), columns=columns, recording=self.rec)

    def close(self) -> None:  # noqa: D102
        if self._closed:
            return
        self._closed = True
        try:
            self._flush()
        finally:
            self.rec.flush()
            self.rec.disconnect()
