"""The vectorized column builder behind the rerun views: decimation is by seq (independent
of batching), the trail carries over flushes, the posterior is split per context id."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from hsmc.sinks.rerun_views import AgentBuffer, context_colors
from hsmc.types import SampleBatch, TruthBatch


def _feed(buf: AgentBuffer, start: int, n: int, ids: list[int]) -> None:
    seq = np.arange(start, start + n)
    b = SampleBatch(seq, seq * 0.01, np.zeros((n, 1)) + seq[:, None], np.ones((n, 1)))
    k = len(ids)
    est = SimpleNamespace(contexts=np.stack([seq % 3, seq % 2], 1), context_ids=np.array(ids),
                          posterior=np.full((n, k), 1.0 / k), surprise=seq * 1.0)
    buf.batches.append((b, est))
    buf.truths.append(TruthBatch(seq, seq % 5, np.full(n, 2.0), np.zeros(n)))


def test_decimation_trail_and_posterior_split() -> None:
    buf = AgentBuffer(every=10, frame_every=100, trail=300)
    for i in range(5):  # odd batch sizes: decimation must not depend on them
        _feed(buf, i * 37, 37, [0, 1])
    _feed(buf, 185, 15, [0, 2, 5])
    cols = buf.drain()
    assert np.array_equal(cols["surprise"].seq, np.arange(0, 200, 10))
    assert np.array_equal(cols["level2"].data["scalars"], (np.arange(0, 200, 10) % 2) * 1.0)
    assert np.array_equal(cols["posterior/ctx1"].seq, np.arange(0, 185, 10))
    assert np.array_equal(cols["posterior/ctx5"].seq, [190])
    assert len(cols["posterior/ctx0"].seq) == 20
    trail = cols["samples"]
    assert np.array_equal(trail.seq, [0, 100])
    assert trail.data["lengths"].tolist() == [1, 11]  # trail of 300 samples = 30 points
    assert np.allclose(cols["wall"].data["strips"][:, :, 0], 2.0)  # phi 0: vertical at x=d
    assert np.allclose(cols["wall"].t, [0.0, 1.0])  # truth timed through the sample clock
    for i in range(4):
        _feed(buf, 200 + i * 100, 100, [0, 1])
    cols = buf.drain()
    assert trail.data["positions"].shape == (12, 2)
    assert cols["samples"].data["lengths"].tolist() == [21, 30, 30, 30]  # carried over
    assert np.array_equal(cols["samples"].data["positions"][-1], [500.0, 1.0])  # frame at seq 500
    assert buf.drain() == {}


def test_context_colors_grey_for_unknown() -> None:
    c = context_colors([-1, 0, 1, 20])
    assert c.shape == (4, 3) and c.dtype == np.uint8
    assert (c[0] == 128).all() and (c[1] == c[3]).all() and (c[1] != c[2]).any()
