"""``hsmc plot FILE.mcap -o DIR``: the rerun views of a recorded run as PNG files.

Why: rerun's viewer cannot be captured headless (it draws a blank canvas without a GPU
surface), so the README's pictures, and anyone without a display, get the same four views
drawn with matplotlib from the MCAP: sensorimotor space, MAP context / truth, posterior per
context, surprise (see the README's rerun views table).
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

import numpy as np

from ..evaluation.plot import (
    context_colour,
    draw_posterior_map,
    draw_truth_band,
    require_pyplot,
    save,
)
from ..evaluation.trace import Trace
from .recording import read_recording

__all__ = ["VIEWS", "draw_views", "register", "run"]

TRAIL = 2000  # samples in the sensorimotor view
ZOOM = 600  # samples in the close-ups of the time series


def _tail(trace: Trace, n: int) -> slice:
    return slice(max(0, len(trace) - n), len(trace))


def _shown(trace: Trace) -> np.ndarray:
    """The level-1 contexts of the last samples: the colour palette of every view."""
    return np.unique(trace.contexts[_tail(trace, TRAIL), 0])


def sensorimotor(plt: Any, trace: Trace) -> Any:
    """First motor vs first sensor dimension of the last samples, by level-1 context."""
    fig, ax = plt.subplots(figsize=(6, 4.5), layout="constrained")
    if trace.motor is None or trace.sensor is None:
        ax.text(0.5, 0.5, "no samples channel in the recording", ha="center")
        return fig
    sl = _tail(trace, TRAIL)
    ctx = trace.contexts[sl, 0]
    for c in np.unique(ctx):
        m = ctx == c
        ax.scatter(trace.motor[sl][m], trace.sensor[sl][m], s=5,
                   color=context_colour(c, _shown(trace)),
                   label="none yet" if c < 0 else f"ctx {c}")
    ax.set(xlabel="motor[0]", ylabel="sensor[0]",
           title=f"sensorimotor space: last {sl.stop - sl.start} samples, by level-1 context")
    ax.legend(fontsize=7, markerscale=3)
    return fig


def contexts(plt: Any, trace: Trace) -> Any:
    """The MAP context id per level and the true configuration, last samples."""
    levels = trace.contexts.shape[1]
    fig, axes = plt.subplots(levels + 1, 1, figsize=(9, 1.3 * (levels + 1) + 0.6),
                             sharex=True, layout="constrained")
    sl = _tail(trace, ZOOM)
    x = trace.sample[sl]
    rows = [("truth", trace.truth[sl] if trace.truth is not None else None)]
    rows += [(f"level {lv + 1}", trace.contexts[sl, lv]) for lv in range(levels)]
    for ax, (name, y) in zip(axes, rows, strict=True):
        if y is not None:
            ax.step(x, y, where="post", lw=1.0, color="black" if name == "truth" else "C0")
            ax.set_yticks(np.unique(y[np.isfinite(y)]).astype(int))
        ax.set_ylabel(name, fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0].set_title(f"MAP context per level / truth, last {len(x)} samples", fontsize=10)
    axes[-1].set_xlabel("step (seq)")
    return fig


def posterior(plt: Any, trace: Trace) -> Any:
    """The level-1 posterior: the whole run as an image, the last samples as lines."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 6), layout="constrained",
                             gridspec_kw={"height_ratios": [2.2, 2, 0.35]})
    draw_posterior_map(axes[0], trace)
    axes[0].set_title("posterior per level-1 context: whole run (grey = share of samples), "
                      f"then the last {ZOOM} samples", fontsize=10)
    sl = _tail(trace, ZOOM)
    zoom = Trace(sample=trace.sample[sl], contexts=trace.contexts[sl],
                 context_ids=trace.context_ids, posterior=trace.posterior[sl],
                 surprise=trace.surprise[sl],
                 truth=None if trace.truth is None else trace.truth[sl])
    for j, c in enumerate(trace.context_ids):
        p = zoom.posterior[:, j]
        if np.any(p > 0.01):
            axes[1].plot(zoom.sample, p, lw=1.0, color=context_colour(c, _shown(trace)),
                         label=f"ctx {c}")
    axes[1].set_ylabel("P(context)")
    axes[1].legend(fontsize=7, ncol=6, loc="upper right")
    draw_truth_band(axes[2], zoom)
    axes[1].sharex(axes[2])
    axes[2].set_xlabel("step (seq)")
    return fig


def surprise(plt: Any, trace: Trace, events: list[dict]) -> Any:
    """−log2 p(sample) over the run, its running mean, and the re-clusterings."""
    fig, ax = plt.subplots(figsize=(9, 3.2), layout="constrained")
    bits = trace.surprise
    ax.plot(trace.sample[::10], bits[::10], lw=0.3, color="0.6",
            label="surprise (every 10th sample)")
    ok = np.isfinite(bits)
    if ok.sum() > 500:
        mean = np.convolve(bits[ok], np.ones(500) / 500, mode="valid")
        ax.plot(trace.sample[ok][499:], mean, lw=1.5, color="C3", label="mean of 500")
    for i, e in enumerate(ev for ev in events if ev.get("kind") == "recluster"):
        ax.axvline(e.get("sample", 0), color="C0", ls=":", lw=1,
                   label="re-clustering" if i == 0 else None)
    ax.set(xlabel="step (seq)", ylabel="bits", title="surprise per sample")
    ax.legend(fontsize=7, loc="upper right")
    return fig


VIEWS = ("sensorimotor", "contexts", "posterior", "surprise")


def draw_views(trace: Trace, events: list[dict], out_dir: str) -> list[str]:
    """Write ``view_<name>.png`` for each of :data:`VIEWS` into ``out_dir``; their paths."""
    plt = require_pyplot()
    os.makedirs(out_dir, exist_ok=True)
    figs = {"sensorimotor": sensorimotor(plt, trace), "contexts": contexts(plt, trace),
            "posterior": posterior(plt, trace), "surprise": surprise(plt, trace, events)}
    paths = []
    for name in VIEWS:
        paths.append(os.path.join(out_dir, f"view_{name}.png"))
        save(figs[name], paths[-1])
    return paths


def run(args: argparse.Namespace) -> int:
    """The ``hsmc plot`` command: one line on stderr and exit 2 on any failure."""
    try:
        require_pyplot()
        trace, events = read_recording(args.file, args.agent)
        paths = draw_views(trace, events, args.out)
    except (ValueError, OSError, ImportError) as exc:  # McapFileError is a ValueError
        print(f"hsmc plot: {exc}", file=sys.stderr)
        return 2
    for p in paths:
        print(p)
    return 0


def register(subparsers: Any) -> None:
    """Add ``hsmc plot``."""
    p = subparsers.add_parser(
        "plot", help="draw the rerun views of a recording as PNG (matplotlib)",
        description="Draw the sensorimotor space, MAP context / truth, posterior per context "
        "and surprise views of a recorded run (an MCAP written by hsmc learn --mcap or hsmc "
        "demo) as view_<name>.png files. Needs the plot extra: pip install 'hsmc[plot]'.")
    p.add_argument("file", metavar="FILE.mcap")
    p.add_argument("-o", "--out", default=".", metavar="DIR", help="output folder (default .)")
    p.add_argument("--agent", default=None, help="agent id (default: the first recorded)")
    p.set_defaults(func=run)
