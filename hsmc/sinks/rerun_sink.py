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
batches at most once per ``flush_seconds``. The README (recording and inspection) has the
measured overhead; ``benchmarks/rerun_overhead.py`` measures it.
"""

from __future__ import annotations

import logging
import os
import time
import uuid
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import events
from .rerun_views import AgentBuffer, Column, context_colors

if TYPE_CHECKING:
    from ..core.learner import Estimate, Learner
    from ..types import SampleBatch, TruthBatch

__all__ = ["RerunSink", "context_colors", "make_blueprint"]

log = logging.getLogger(__name__)


def make_blueprint() -> Any:
    """The default layout: world, sensorimotor, spectral and transition views on top, the
    tracking plots below, the event log at the bottom."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial2DView(
                    origin="/world", name="world (truth)",
                    visual_bounds=rrb.VisualBounds2D(x_range=[-1.0, 7.0], y_range=[-4.0, 4.0]),
                ),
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


def _check_viewer(url: str, timeout: float = 1.0) -> None:
    """Fail fast (ValueError) when no viewer listens at ``url``: rerun itself would retry
    silently and then stall shutdown for about ten seconds."""
    import socket
    from urllib.parse import urlparse

    u = urlparse(url)
    if u.scheme not in ("rerun", "rerun+http", "rerun+https") or not u.hostname:
        raise ValueError(f"rerun viewer URL must look like rerun+http://HOST:9876/proxy: {url!r}")
    try:
        socket.create_connection((u.hostname, u.port or 9876), timeout=timeout).close()
    except OSError as exc:
        raise ValueError(f"no rerun viewer at {url} ({exc.strerror or exc}); start one "
                         "with `rerun`") from None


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
        blueprint = make_blueprint()
        sinks = []
        if path is not None:
            sinks.append(rr.FileSink(path))
            blueprint.save(self.app_id, os.path.splitext(path)[0] + ".rbl")
        if connect is not None:
            _check_viewer(connect)
            sinks.append(rr.GrpcSink(connect))
        self.rec.set_sinks(*sinks, default_blueprint=blueprint)
        self.rec.send_recording_name(f"hsmc run {self.run_id}")
        self._agents: dict[str, AgentBuffer] = {}
        self._named: set[str] = set()
        self._pending = 0
        self._inspect_failed = False
        self._send_failed = 0
        self._last_flush = time.monotonic()
        self._closed = False

    # -- helpers -------------------------------------------------------------------------
    def _agent(self, agent: str) -> AgentBuffer:
        a = self._agents.get(agent)
        if a is None:
            a = self._agents[agent] = AgentBuffer(self.every, self.frame_every, self.trail)
            self.rec.log(f"world/{agent}/robot", self._rr.Points2D(
                [[0.0, 0.0]], radii=0.08, colors=[[40, 40, 40]]), static=True)
            for sub, name, points in (("tracking/surprise/{a}", "{a} surprise", False),
                                      ("tracking/contexts/{a}/truth", "{a} true config", False)):
                self._style(sub.format(a=agent), name.format(a=agent), points)
        return a

    def _style(self, path: str, name: str, points: bool) -> None:
        if path in self._named:
            return
        self._named.add(path)
        rr = self._rr
        style = rr.SeriesPoints(names=name, marker_sizes=2.0) if points else \
            rr.SeriesLines(names=name)
        self.rec.log(path, style, static=True)

    def _set_time(self, a: AgentBuffer) -> None:
        last = a.last_time()
        if last is not None:
            self.rec.set_time("step", sequence=last[0])
            self.rec.set_time("sim_time", duration=last[1])

    # -- Sink ----------------------------------------------------------------------------
    def on_samples(self, agent: str, batch: SampleBatch, payload: bytes, encoding: str) -> None:
        """Samples are drawn from ``on_estimates`` (they need the context colour)."""

    def on_truth(self, agent: str, truth: TruthBatch, payload: bytes, encoding: str) -> None:  # noqa: D102
        self._agent(agent).truths.append(truth)
        self._pending += 1
        self._maybe_flush()

    def on_estimates(  # noqa: D102
        self, agent: str, batch: SampleBatch, est: Estimate, payload: bytes, encoding: str
    ) -> None:
        if len(batch):
            self._agent(agent).batches.append((batch, est))
            self._pending += 1
            self._maybe_flush()

    def on_event(self, agent: str, event: dict[str, Any]) -> None:  # noqa: D102
        a = self._agent(agent)
        kind = str(event.get("kind", "event"))
        text = f"{kind}: " + ", ".join(f"{k}={v}" for k, v in event.items() if k != "kind")
        self._set_time(a)
        self.rec.log(f"events/{agent}", self._rr.TextLog(text, level=events.level(event)))

    def on_recluster(self, agent: str, learner: Learner) -> None:  # noqa: D102
        rr = self._rr
        a = self._agent(agent)
        self._flush()  # dm and time of the newest sample
        try:
            info = learner.inspect()
        except Exception as exc:  # inspection must never stop the service
            log.log(logging.DEBUG if self._inspect_failed else logging.WARNING,
                    "learner.inspect() failed: %s", exc)
            self._inspect_failed = True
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

    # -- batching ------------------------------------------------------------------------
    def _maybe_flush(self) -> None:
        if self._pending >= 2000 or time.monotonic() - self._last_flush >= self.flush_seconds:
            self._flush()

    _PATHS = {"samples": "sensorimotor/{a}/samples", "beam": "world/{a}/beam",
              "wall": "world/{a}/wall", "truth": "tracking/contexts/{a}/truth",
              "surprise": "tracking/surprise/{a}"}

    def _path(self, agent: str, sub: str) -> str:
        if sub in self._PATHS:
            return self._PATHS[sub].format(a=agent)
        if sub.startswith("level"):
            path = f"tracking/contexts/{agent}/{sub}"
            self._style(path, f"{agent} MAP {sub.replace('level', 'level ')}", True)
            return path
        path = f"tracking/{sub.split('/')[0]}/{agent}/{sub.split('/', 1)[1]}"
        self._style(path, f"{agent} context {sub.rsplit('ctx', 1)[-1]}", False)
        return path

    def _flush(self) -> None:
        self._last_flush, self._pending = time.monotonic(), 0
        for agent, a in self._agents.items():
            try:
                self._send(agent, a.drain())
            except Exception as exc:  # logging must never stop the service
                self._send_failed += 1
                log.log(logging.DEBUG if self._send_failed > 1 else logging.WARNING,
                        "rerun: dropped a flush for agent %s (%s)", agent, exc)

    def _send(self, agent: str, columns: dict[str, Column]) -> None:
        """One ``send_columns`` per entity with rows since the last flush."""
        rr = self._rr
        for sub, c in columns.items():
            if not len(c.seq):
                continue
            idx = [rr.TimeColumn("step", sequence=c.seq)]
            if np.all(np.isfinite(c.t)):
                idx.append(rr.TimeColumn("sim_time", duration=c.t))
            if c.kind == "scalars":
                data = rr.Scalars.columns(scalars=c.data["scalars"])
            elif c.kind == "strips":
                ones = np.ones(len(c.seq), dtype=np.int64)
                data = rr.LineStrips2D.columns(strips=c.data["strips"]).partition(ones)
            else:
                data = rr.Points2D.columns(
                    positions=c.data["positions"], colors=c.data["colors"]
                ).partition(c.data["lengths"])
            rr.send_columns(self._path(agent, sub), indexes=idx, columns=data, recording=self.rec)

    def close(self) -> None:  # noqa: D102
        if self._closed:
            return
        self._closed = True
        try:
            self._flush()
        finally:
            # bounded: an unreachable viewer must not hold up a SIGTERM shutdown
            try:
                self.rec.flush(timeout_sec=2.0)
            except Exception as exc:
                log.warning("rerun: could not flush everything: %s", exc)
            try:
                self.rec.disconnect()
            except Exception as exc:
                log.warning("rerun: disconnect failed: %s", exc)
