"""One agent's recorded run as a :class:`~hsmc.evaluation.trace.Trace`, read from MCAP.

Why from the MCAP and not the ``.rrd``: the MCAP holds every sample, truth and estimate in
the wire contract's own messages, which hsmc reads with its own reader and decoders; the
``.rrd`` holds only what the rerun sink decimated for the viewer.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

from ..evaluation.trace import Trace, posterior_columns
from ..mcap.reader import iter_mcap
from ..wire import decode_estimates, decode_event, decode_samples, decode_truth, keys

__all__ = ["read_recording"]


def _last_per_seq(seq: np.ndarray) -> np.ndarray:
    """Indices keeping the last row of every seq, in seq order (a replay may repeat)."""
    _, last = np.unique(seq[::-1], return_index=True)
    return len(seq) - 1 - last


def read_recording(path: str, agent: str | None = None) -> tuple[Trace, list[dict[str, Any]]]:
    """(trace of every estimated sample, events) of ``agent`` (default: the first agent
    with estimates). Samples and truth are matched to estimates by seq. Raises
    :class:`~hsmc.mcap.reader.McapFileError` on a damaged file and ``ValueError`` when the
    file holds no estimates or a message does not decode."""
    data: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for key, payload, enc, _t in iter_mcap(path):
        ak = keys.split(key)
        if ak is None or (agent is not None and ak[0] != agent):
            continue
        d = data[ak[0]]
        if ak[1] == keys.ESTIMATES:
            d["est"].append(decode_estimates(payload, enc))
        elif ak[1] == keys.SAMPLES:
            d["samples"].append(decode_samples(payload, enc))
        elif ak[1] == keys.TRUTH:
            d["truth"].append(decode_truth(payload, enc))
        elif ak[1] == keys.EVENTS:
            d["events"].append(decode_event(payload, enc))
    with_est = [a for a, d in data.items() if d["est"]]
    if not with_est:
        raise ValueError(f"{path}: no estimates channel"
                         f"{f' for agent {agent!r}' if agent else ''} (record with --mcap)")
    d = data[with_est[0]]
    est = d["est"]
    seq = np.concatenate([e["seq"] for e in est])
    ids, post = posterior_columns([e["context_ids"] for e in est], [e["posterior"] for e in est])
    levels = max(e["contexts"].shape[1] for e in est)
    ctx = np.concatenate([np.pad(e["contexts"], ((0, 0), (0, levels - e["contexts"].shape[1])),
                                 constant_values=-1) for e in est])
    keep = _last_per_seq(seq)
    seq, ctx, post = seq[keep], ctx[keep], post[keep]
    bits = np.concatenate([e["surprise"] for e in est])[keep]
    motor = sensor = truth = None
    if d["samples"]:
        s_seq = np.concatenate([s.seq for s in d["samples"]])
        motor = _match(seq, s_seq, np.concatenate([s.motor[:, 0] for s in d["samples"]]))
        sensor = _match(seq, s_seq, np.concatenate([s.sensor[:, 0] for s in d["samples"]]))
    if d["truth"]:
        t_seq = np.concatenate([t.seq for t in d["truth"]])
        truth = _match(seq, t_seq, np.concatenate([t.config for t in d["truth"]]).astype(float))
    trace = Trace(sample=seq, contexts=ctx, context_ids=ids, posterior=post, surprise=bits,
                  truth=truth, motor=motor, sensor=sensor)
    return trace, d["events"]


def _match(seq: np.ndarray, other_seq: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values`` (indexed like ``other_seq``) at each of ``seq``; NaN where missing."""
    keep = _last_per_seq(other_seq)
    o_seq, vals = other_seq[keep], values[keep]  # sorted by seq
    pos = np.minimum(np.searchsorted(o_seq, seq), max(len(o_seq) - 1, 0))
    out = np.full(len(seq), np.nan)
    if len(o_seq):
        hit = o_seq[pos] == seq
        out[hit] = vals[pos[hit]]
    return out
