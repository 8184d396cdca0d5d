"""The rerun sink: every view's entity is logged, the file and its blueprint verify."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from hsmc.sim import WallWorld, preset
from hsmc.sinks.rerun_sink import RerunSink
from hsmc.types import SampleBatch, TruthBatch

ENV = {**os.environ, "RERUN_ANALYTICS": "0"}


class _FakeLearner:
    def inspect(self) -> dict[str, np.ndarray]:
        rng = np.random.default_rng(0)
        pc = rng.integers(-1, 3, 20)
        return {"prototypes": rng.normal(size=(20, 2)), "prototype_context": pc,
                "embedding": rng.normal(size=(20, 3)), "embedding_context": pc,
                "transition_matrix": rng.poisson(2.0, (20, 20)).astype(float),
                "order": np.argsort(pc, kind="stable"), "version": 1, "levels": []}


def test_rerun_sink_writes_views_and_verifies(tmp_path: Path, rerun_bin) -> None:
    path = tmp_path / "run.rrd"
    sink = RerunSink(str(path), run_id="test-run", app_id="hsmc.test")
    assert sink.app_id == "hsmc_test"
    world = WallWorld(preset("translate5"), seed=1)
    for i in range(30):
        c = world.step(100)
        b = SampleBatch(c.seq, c.t, c.motor, c.sensor)
        ctx = np.stack([c.config, c.config // 2], 1)
        est = SimpleNamespace(states=c.seq % 7, contexts=ctx, context_ids=np.arange(5),
                              posterior=np.eye(5)[c.config], surprise=np.ones(100))
        sink.on_truth("r1", TruthBatch(c.seq, c.config, c.d, c.phi), b"", "")
        sink.on_samples("r1", b, b"", "")
        sink.on_estimates("r1", b, est, b"", "")
        if i % 10 == 9:
            sink.on_event("r1", {"kind": "recluster", "sample": int(c.seq[-1])})
            sink.on_recluster("r1", _FakeLearner())
    sink.on_event("r1", {"kind": "dropped", "count": 3})
    sink.close()
    rbl = path.with_suffix(".rbl")
    assert rbl.exists()
    res = subprocess.run([rerun_bin, "rrd", "verify", str(path), str(rbl)], env=ENV,
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    text = subprocess.run([rerun_bin, "rrd", "print", str(path)], env=ENV, capture_output=True,
                          text=True, timeout=60).stdout
    for entity in ("/world/r1/wall", "/world/r1/beam", "/sensorimotor/r1/samples",
                   "/sensorimotor/r1/prototypes", "/spectral/r1", "/transitions/r1",
                   "/tracking/posterior/r1/ctx0", "/tracking/contexts/r1/level2",
                   "/tracking/contexts/r1/truth", "/tracking/surprise/r1", "/events/r1"):
        assert f" - {entity} - " in text, entity
    assert "test-run" in text and "hsmc_test" in text
