"""Metrics for worlds that change: accuracy over time, how fast a new configuration gets
a context of its own, and whether a returning configuration gets its old id back.

All take the per-sample truth (configuration index, -1 unknown) and the per-sample
context ids of one level (-1 before the first partition).
"""

from __future__ import annotations

import numpy as np

from .metrics import adjusted_rand

__all__ = ["ari_curve", "largest_share", "detection_latency", "confirmed_latency",
           "id_changes", "id_recall", "first_seen"]


def ari_curve(truth: np.ndarray, labels: np.ndarray, block: int = 2000) -> list[float]:
    """ARI per block of ``block`` samples (a block with one true configuration scores 1.0
    when it has one context, else 0.0)."""
    out = []
    for i in range(0, len(truth), block):
        t, lab = truth[i : i + block], labels[i : i + block]
        if len(np.unique(t)) == 1:
            out.append(1.0 if len(np.unique(lab)) == 1 and lab[0] >= 0 else 0.0)
        else:
            out.append(adjusted_rand(t, lab))
    return out


def largest_share(labels: np.ndarray) -> float:
    """Share of the samples held by the most frequent context."""
    ok = labels[labels >= 0]
    return float(np.bincount(ok - ok.min()).max() / len(labels)) if len(ok) else 0.0


def first_seen(truth: np.ndarray) -> dict[int, int]:
    """Sample index of each configuration's first appearance."""
    vals, first = np.unique(truth, return_index=True)
    return {int(v): int(f) for v, f in zip(vals, first, strict=True) if v >= 0}


def _owner(truth, labels, c, lo, hi, purity=0.8) -> int | None:
    """The context configuration c has of its own in samples [lo, hi), or None: its most
    frequent context there holds >= ``purity`` of its (at least 50) samples, and that
    context is the most frequent one of no other configuration."""
    t, lab = truth[lo:hi], labels[lo:hi]
    mine = lab[t == c]
    if len(mine) < 50 or (mine < 0).all():
        return None
    ids, n = np.unique(mine, return_counts=True)
    best = ids[np.argmax(n)]
    if best < 0 or n.max() < purity * len(mine):
        return None
    for o in np.unique(t):
        if o == c or o < 0:
            continue
        other = lab[t == o]
        oi, on = np.unique(other, return_counts=True)
        if len(other) and oi[np.argmax(on)] == best:
            return None
    return int(best)


def detection_latency(truth: np.ndarray, labels: np.ndarray, start: int = 1,
                      step: int = 500, span: int = 2000) -> dict[int, int | None]:
    """For each configuration first appearing at or after sample ``start``: samples from
    its first appearance until the onset of a context of its own, checked every ``step``
    samples; None if never.

    The onset is the first checked sample t from which the configuration owns a context
    (see :func:`_owner`) over [t, t + span) and still owns one over [t + span, t + 2 span)
    (the same one or, when a later partition renamed it, another). The window looks
    forward from t, so a labelling that becomes right at sample t0 + L reads L to within
    a step; a trailing window (:func:`confirmed_latency`) reads the end of its own span
    instead, up to 0.8 span later. The second span rejects a context held only briefly,
    such as a few samples that happen to share a context early on."""
    def onset(c: int, t0: int) -> int | None:
        for t in range(t0, len(truth), step):
            if (_owner(truth, labels, c, t, t + span) is not None
                    and _still_owns(truth, labels, c, t + span, t + 2 * span)):
                return t - t0
        return None

    return _per_new_configuration(truth, start, onset)


def _per_new_configuration(truth: np.ndarray, start: int, latency) -> dict[int, int | None]:
    """``latency(c, t0)`` for each configuration c first seen at t0 >= ``start``."""
    return {c: latency(c, t0) for c, t0 in first_seen(truth).items() if t0 >= start}


def _still_owns(truth, labels, c, lo, hi) -> bool:
    """Does c own a context over [lo, hi)? True when c has too few samples there to
    tell (the stream or its phase ends)."""
    if (truth[lo:hi] == c).sum() < 50:
        return True
    return _owner(truth, labels, c, lo, hi) is not None


def confirmed_latency(truth: np.ndarray, labels: np.ndarray, start: int = 1,
                      step: int = 500, span: int = 2000) -> dict[int, int | None]:
    """For each configuration first appearing at or after sample ``start``: samples from
    its first appearance until, over a trailing span of ``span`` samples, it has a context
    of its own, checked every ``step`` samples; None if never. This is when a look back
    over ``span`` samples confirms the context, so it lags the onset
    (:func:`detection_latency`) by most of a span."""
    def confirmed(c: int, t0: int) -> int | None:
        for end in range(t0 + step, len(truth) + 1, step):
            if _owner(truth, labels, c, max(t0, end - span), end) is not None:
                return end - t0
        return None

    return _per_new_configuration(truth, start, confirmed)


def id_changes(truth: np.ndarray, labels: np.ndarray, start: int, onsets: dict[int, int | None],
               block: int = 2000) -> int:
    """How often a configuration's context changes its id after the world first changes
    (sample ``start``): per block of ``block`` samples, each configuration's most frequent
    id, counted where it differs from that configuration's previous block's (blocks where
    it has fewer than 50 samples are skipped). A configuration first seen at or after
    ``start`` is counted from its onset (``onsets``: :func:`detection_latency`); one that
    never gets a context of its own is not counted. A context that a later partition
    renames adds one, and so does a returning configuration that gets a new id."""
    total = 0
    for c, t0 in first_seen(truth).items():
        lo = start
        if t0 >= start:
            if onsets.get(c) is None:
                continue
            lo = t0 + onsets[c]
        last = None
        for a in range(lo, len(truth), block):
            mine = labels[a : a + block][truth[a : a + block] == c]
            best = _mode(mine) if len(mine) >= 50 else None
            if best is None:
                continue
            total += int(last is not None and best != last)
            last = best
    return total


def id_recall(truth: np.ndarray, labels: np.ndarray, phase_starts: list[int],
              settle: int = 3000) -> float | None:
    """Share of configurations that are absent for at least one whole phase and then
    return, whose most frequent id after the return (from ``settle`` samples on) equals
    their most frequent id over the last phase they were seen in before. None if no
    configuration returns."""
    bounds = [0, *phase_starts, len(truth)]
    phases = [truth[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    hits, total = 0, 0
    for c in np.unique(truth[truth >= 0]):
        present = [bool((p == c).any()) for p in phases]
        for i in range(2, len(phases)):
            if present[i] and not present[i - 1] and any(present[: i - 1]):
                before = max(j for j in range(i - 1) if present[j])
                a, b = bounds[before], bounds[before + 1]
                old = _mode(labels[a:b][truth[a:b] == c])
                lo = bounds[i] + settle
                new = _mode(labels[lo : bounds[i + 1]][truth[lo : bounds[i + 1]] == c])
                total += 1
                hits += int(old is not None and old == new)
    return hits / total if total else None


def _mode(x: np.ndarray) -> int | None:
    x = x[x >= 0]
    if not len(x):
        return None
    ids, n = np.unique(x, return_counts=True)
    return int(ids[np.argmax(n)])
