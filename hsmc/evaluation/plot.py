"""Figures of estimates against the truth: ``hsmc eval --plot`` and the drawing pieces the
recording views (:mod:`hsmc.plots.views`) share.

Why matplotlib and not rerun: rerun's viewer needs a GPU surface and draws a blank canvas
headless, so pictures for the README and for a CI artifact are drawn here from the same
arrays. matplotlib is an optional extra (``pip install 'hsmc[plot]'``), imported only when
a figure is drawn, always with the Agg backend (no display needed).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .trace import Trace

__all__ = ["PlotUnavailable", "require_pyplot", "context_colour", "draw_ari_curves",
           "draw_posterior_map", "draw_truth_band", "draw_phase_starts", "save", "plot_eval"]

BLOCK = 2000  # samples per point of the ARI curves (hsmc.evaluation.openworld.ari_curve)
MISSING = "install the plot extra: pip install 'hsmc[plot]'"


class PlotUnavailable(ImportError):
    """matplotlib is not installed (the message says how to install it)."""


def require_pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend, or :class:`PlotUnavailable`."""
    try:
        import matplotlib
    except ImportError:
        raise PlotUnavailable(MISSING) from None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def context_colour(cid: int, ids: Sequence[int] = ()) -> Any:
    """The colour of context ``cid``: by its rank among ``ids`` (the contexts a figure
    shows, so up to ten of them never share a colour), else by the id itself; grey for
    no context yet. Figures drawn with the same ``ids`` agree."""
    if cid < 0:
        return (0.7, 0.7, 0.7, 1.0)
    from matplotlib import colormaps

    ranked = sorted(int(i) for i in ids)
    index = ranked.index(int(cid)) if int(cid) in ranked else int(cid)
    return colormaps["tab10"](index % 10)


def draw_ari_curves(ax: Any, runs: Sequence[dict], phase_starts: Sequence[int] = ()) -> None:
    """Per-block ARI of each run: level 1 solid, top level dashed, one colour per seed."""
    for i, r in enumerate(runs):
        colour = f"C{i % 10}"
        for key, style, lab in (("ari_curve_level1", "-", "level 1"), ("ari_curve", "--", "top")):
            curve = r.get(key) or []
            x = (np.arange(len(curve)) + 0.5) * BLOCK
            ax.plot(x, curve, style, color=colour, lw=1.2, label=f"seed {r['seed']} {lab}")
    draw_phase_starts(ax, phase_starts)
    ax.set_ylim(-0.05, 1.05)
    ax.set_ylabel(f"ARI per {BLOCK} samples")
    ax.legend(fontsize=7, ncol=min(4, 2 * len(runs)), loc="lower right")
    ax.grid(alpha=0.3)


def draw_posterior_map(ax: Any, trace: Trace) -> None:
    """The level-1 posterior as an image: one row per context id, time to the right."""
    if len(trace) == 0 or len(trace.context_ids) == 0:
        ax.text(0.5, 0.5, "no partition yet", ha="center", transform=ax.transAxes)
        return
    k = len(trace.context_ids)
    ax.imshow(trace.posterior.T, aspect="auto", cmap="Greys", vmin=0.0, vmax=1.0,
              interpolation="antialiased", interpolation_stage="rgba",  # grey = share
              extent=(trace.sample[0], trace.sample[-1], k - 0.5, -0.5))
    ax.set_yticks(range(k), [f"ctx {c}" for c in trace.context_ids], fontsize=7)
    ax.set_ylabel("P(level-1 context)")
    draw_phase_starts(ax, trace.phase_starts)


def draw_truth_band(ax: Any, trace: Trace) -> None:
    """The true configuration as a colour band (its own palette: truth indices are not
    context ids)."""
    if trace.truth is None or len(trace) == 0:
        ax.set_axis_off()
        return
    truth = np.asarray(trace.truth, dtype=float)
    ax.imshow(truth[None, :], aspect="auto", cmap="Set2", interpolation="antialiased",
              interpolation_stage="rgba",
              vmin=0, vmax=max(7.0, float(np.max(truth))),
              extent=(trace.sample[0], trace.sample[-1], 0, 1))
    ax.set_yticks([0.5], ["truth"], fontsize=8)
    draw_phase_starts(ax, trace.phase_starts)


def draw_phase_starts(ax: Any, starts: Sequence[int]) -> None:
    """A dashed red line where each phase of a scheduled world begins."""
    for s in starts:
        ax.axvline(s, color="tab:red", ls=":", lw=1.2)


def save(fig: Any, path: str, dpi: int = 90) -> None:
    """Write ``fig`` as PNG (small enough to commit) and free it."""
    import matplotlib.pyplot as plt

    try:
        fig.savefig(path, dpi=dpi)
    finally:
        plt.close(fig)


def plot_eval(result: dict, traces: Sequence[Trace], path: str) -> None:
    """``hsmc eval --plot``: the ARI curves of every run and, for the first run, the
    level-1 posterior over time above the true configuration."""
    plt = require_pyplot()
    runs = result["runs"]
    starts = traces[0].phase_starts if traces else ()
    fig, axes = plt.subplots(3, 1, figsize=(10, 6.4), sharex=True,
                             gridspec_kw={"height_ratios": [3, 3, 0.4]}, layout="constrained")
    draw_ari_curves(axes[0], runs, starts)
    title = f"{runs[0]['scenario']}: ARI per block vs truth"
    if traces:
        draw_posterior_map(axes[1], traces[0])
        draw_truth_band(axes[2], traces[0])
        title += f"; posterior of seed {runs[0]['seed']} (every 10th sample)"
    axes[0].set_title(title + ("; red: phase starts" if starts else ""), fontsize=10)
    axes[-1].set_xlabel("sample (scored pass)")
    save(fig, path)
