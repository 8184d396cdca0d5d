"""Pictures: ``hsmc eval --plot``, ``hsmc plot`` (the rerun views drawn with matplotlib from
an MCAP), the trace they draw from, and one-line failures (no traceback, exit 2)."""

from __future__ import annotations

import shutil
import struct
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from hsmc.evaluation.plot import plot_eval
from hsmc.evaluation.trace import Trace, trace_of_parts
from hsmc.plots.recording import read_recording
from hsmc.plots.views import VIEWS, draw_views


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    return struct.unpack(">II", data[16:24])


def _trace(n: int = 3000) -> Trace:
    rng = np.random.default_rng(0)
    truth = (np.arange(n) // 100) % 3
    ctx = np.stack([truth + 4, truth // 2], axis=1)
    ctx[:200] = -1
    post = np.eye(3)[truth] * 0.9 + 0.1 / 3
    return Trace(sample=np.arange(n), contexts=ctx, context_ids=np.array([4, 5, 6]),
                 posterior=post, surprise=rng.uniform(1, 8, n), truth=truth.astype(float),
                 motor=rng.uniform(-1, 1, n), sensor=rng.uniform(1, 3, n),
                 phase_starts=(1500,))


def test_trace_puts_every_block_on_one_set_of_columns():
    part = lambda ids, n, v: SimpleNamespace(  # noqa: E731
        states=np.zeros(n), contexts=np.full((n, 2), v), context_ids=np.array(ids),
        posterior=np.tile(np.eye(len(ids) or 1)[0, : len(ids)], (n, 1)), surprise=np.ones(n))
    tr = trace_of_parts([part([], 5, -1), part([3, 7], 5, 3), part([7, 9], 5, 7)], start=2,
                        every=4, truth=np.arange(13))
    assert tr.sample.tolist() == [0, 4, 8, 12]  # from sample 2 on, every 4th
    assert tr.context_ids.tolist() == [3, 7, 9]
    assert tr.posterior.tolist() == [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 1, 0]]
    assert tr.truth.tolist() == [0, 4, 8, 12] and tr.contexts[:, 0].tolist() == [-1, 3, 7, 7]


def test_eval_plot_and_views_write_pngs_of_the_expected_size(tmp_path):
    runs = [{"scenario": "synthetic", "seed": s, "ari_curve": [0.5, 0.9],
             "ari_curve_level1": [0.6, 1.0]} for s in (0, 1)]
    plot_eval({"runs": runs}, [_trace()], str(tmp_path / "eval.png"))
    assert _png_size(tmp_path / "eval.png") == (900, 576)  # 10 x 6.4 in at 90 dpi
    paths = draw_views(_trace(), [{"kind": "recluster", "sample": 1200}], str(tmp_path))
    assert [Path(p).name for p in paths] == [f"view_{v}.png" for v in VIEWS]
    sizes = {Path(p).name: _png_size(Path(p)) for p in paths}
    assert sizes["view_sensorimotor.png"] == (540, 405)
    assert sizes["view_surprise.png"] == (810, 288)
    assert all(0 < Path(p).stat().st_size < 200_000 for p in paths)


def test_hsmc_eval_plot_writes_a_png(tmp_path, hsmc):
    out = tmp_path / "eval.png"
    r = hsmc("eval", "--scenario", "translate5", "--steps", "6000", "--seeds", "0",
             "--no-baseline", "--json", "--plot", str(out), timeout=120)
    assert r.returncode == 0, r.stderr
    assert "trace" not in r.stdout  # the JSON holds the metrics only
    assert _png_size(out) == (900, 576)


@pytest.fixture(scope="module")
def learned(tmp_path_factory, fixtures) -> Path:
    """The translate5 fixture learned offline: samples, truth, estimates and events."""
    out = tmp_path_factory.mktemp("rec") / "learned.mcap"
    r = subprocess.run([sys.executable, "-m", "hsmc", "learn", "--input",
                        str(fixtures / "translate5.mcap"), "--mcap", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return out


def test_views_of_a_learned_recording(learned, tmp_path, hsmc):
    trace, events = read_recording(str(learned))
    assert len(trace) == 20000 and np.isfinite(trace.truth).all()
    assert np.isfinite(trace.motor).all() and trace.contexts.shape[1] == 2
    assert any(e.get("kind") == "recluster" for e in events)
    r = hsmc("plot", str(learned), "-o", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert all((tmp_path / f"view_{v}.png").stat().st_size > 0 for v in VIEWS)


def _one_line_exit_2(r) -> None:
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_a_missing_damaged_or_estimate_free_mcap_is_one_line_and_exit_2(
        tmp_path, hsmc, fixtures, learned):
    _one_line_exit_2(hsmc("plot", str(tmp_path / "nope.mcap"), "-o", str(tmp_path)))
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(learned.read_bytes()[: learned.stat().st_size // 2])
    _one_line_exit_2(hsmc("plot", str(cut), "-o", str(tmp_path)))
    shutil.copy(fixtures / "translate5.mcap", tmp_path / "samples_only.mcap")
    r = hsmc("plot", str(tmp_path / "samples_only.mcap"), "-o", str(tmp_path))
    _one_line_exit_2(r)
    assert "no estimates" in r.stderr


def test_without_matplotlib_the_commands_say_how_to_install_it(tmp_path, learned):
    code = ("import sys; sys.modules['matplotlib'] = None; from hsmc.cli import main; "
            "sys.exit(main(sys.argv[1:]))")
    r = subprocess.run([sys.executable, "-c", code, "plot", str(learned), "-o", str(tmp_path)],
                       capture_output=True, text=True, timeout=60)
    _one_line_exit_2(r)
    assert "pip install 'hsmc[plot]'" in r.stderr
