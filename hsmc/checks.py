"""A reusable check suite for the learner: ``check_learner(config, motor, sensor)``.

Like scikit-learn's ``check_estimator`` or river's ``check_estimator``: the properties
every configuration must keep, run on one stream of samples --

* **determinism**: the same stream in the same batches gives byte-identical estimates,
  events and state;
* **batching invariance**: discrete outputs (states, contexts, versions) do not depend on
  how the stream is cut into batches (``learn_one`` included); floats agree to rounding;
* **snapshot exactness**: a learner restored from a snapshot (bytes or file) at any point
  -- warming up, with a re-clustering pending, settled -- continues with the estimates
  and state of the original;
* **bad input**: NaN/inf, wrong shapes, mismatched lengths, empty batches, non-numbers and
  a changed dimension raise ``ValueError`` naming the field and leave the learner as it was;
* **input not mutated**: read-only input arrays are accepted and never changed.

Each check raises ``AssertionError`` saying what differed. Keep streams short (a few
thousand samples, ``first_recluster`` lowered) so that every check sees re-clusterings.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from . import persist
from .core.config import LearnerConfig
from .core.estimate import Estimate
from .core.learner import Learner

__all__ = ["check_learner", "CHECKS", "assert_same_state"]

FIELDS = ("states", "contexts", "posterior", "context_ids", "surprise", "version")


def _feed(lr: Learner, motor: np.ndarray, sensor: np.ndarray,
          sizes: Sequence[int]) -> list[Estimate]:
    out, i = [], 0
    for n in sizes:
        if i >= len(motor):
            break
        out.append(lr.learn_many(motor[i:i + n], sensor[i:i + n]))
        i += n
    return out


def _cat(ests: list[Estimate], field: str) -> np.ndarray:
    return np.concatenate([getattr(e, field) for e in ests])


def _dense_posterior(ests: list[Estimate]) -> tuple[np.ndarray, np.ndarray]:
    """Posteriors of batches with different columns on the union of their context ids."""
    ids = np.unique(np.concatenate([e.context_ids for e in ests]))
    rows = []
    for e in ests:
        p = np.zeros((len(e), len(ids)))
        p[:, np.searchsorted(ids, e.context_ids)] = e.posterior
        rows.append(p)
    return ids, np.vstack(rows) if rows else np.zeros((0, len(ids)))


def _assert_same_estimates(a: list[Estimate], b: list[Estimate], what: str) -> None:
    """Byte-identical estimates, batch by batch."""
    assert len(a) == len(b), f"{what}: {len(a)} batches against {len(b)}"
    for i, (x, y) in enumerate(zip(a, b, strict=True)):
        for f in FIELDS:
            u, v = getattr(x, f), getattr(y, f)
            assert u.dtype == v.dtype and u.shape == v.shape and u.tobytes() == v.tobytes(), \
                f"{what}: batch {i}, field {f!r} differs"


def assert_same_state(a: dict[str, Any], b: dict[str, Any], what: str = "state") -> None:
    """Two ``Learner.state_dict()`` are equal: same keys, arrays and meta record (as the
    JSON a snapshot stores: a tuple and a list of the same numbers are the same)."""
    assert a.keys() == b.keys(), f"{what}: keys differ ({sorted(a.keys() ^ b.keys())})"
    for k in a:
        if k == "meta":
            assert json.dumps(a[k], sort_keys=True) == json.dumps(b[k], sort_keys=True), \
                f"{what}: meta record differs"
        else:
            assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k], equal_nan=True), \
                f"{what}: array {k!r} differs"


def _read_only(*arrays: np.ndarray) -> list[np.ndarray]:
    out = []
    for a in arrays:
        a = np.array(a, dtype=float)
        a.flags.writeable = False
        out.append(a)
    return out


class _Run:
    """The reference run: the stream in batches of ``batch``, with its estimates, events,
    and its state at every batch boundary (``snapshot(i)``: the snapshot it would have
    written there, ``persist.dumps`` of that state)."""

    def __init__(self, config: LearnerConfig, motor, sensor, batch: int) -> None:
        self.motor, self.sensor = _read_only(motor, sensor)
        self.sizes = [batch] * (-(-len(self.motor) // batch))
        lr = Learner(config)
        self.ests: list[Estimate] = []
        self.events: list[list[dict[str, Any]]] = []
        self.states: list[dict[str, Any]] = [lr.state_dict()]
        for est in self._batches(lr):
            self.ests.append(est)
            self.events.append(lr.pop_events())
            self.states.append(lr.state_dict())
        self.pending = [s["meta"]["pending"] is not None for s in self.states]
        self.ready = [s["meta"]["partition"] is not None for s in self.states]
        self.final = self.states[-1]
        self.learner = lr

    def snapshot(self, i: int) -> bytes:
        return persist.dumps(self.states[i])

    def _batches(self, lr: Learner):
        i = 0
        for n in self.sizes:
            yield lr.learn_many(self.motor[i:i + n], self.sensor[i:i + n])
            i += n

    def cuts(self) -> list[int]:
        """Batch boundaries to resume at: in the warm-up, with a re-clustering pending,
        right after a partition took effect, and late in the stream."""
        n = len(self.ests)
        picks = {1 if n > 1 else 0, n - 1}
        for flags in (self.pending, self.ready):
            picks.update(i for i in range(1, n) if flags[i] and not flags[i - 1])
        return sorted(p for p in picks if 0 < p < n)

    def start(self, cut: int) -> int:
        return sum(self.sizes[:cut])


def check_determinism(run: _Run, config: LearnerConfig) -> None:
    lr = Learner(config)
    ests = _feed(lr, run.motor, run.sensor, run.sizes)
    _assert_same_estimates(run.ests, ests, "same stream, same batches")
    assert lr.pop_events() == [e for ev in run.events for e in ev], "events differ"
    assert_same_state(run.final, lr.state_dict(), "same stream, same batches")


def check_batching(run: _Run, config: LearnerConfig) -> None:
    n = len(run.motor)
    rng = np.random.default_rng(0)
    sizes = rng.integers(1, 250, n).tolist()
    other = _feed(Learner(config), run.motor, run.sensor, sizes)
    k = min(n, config.warmup + 3 * config.block)
    lr = Learner(config)
    ones = [lr.learn_one(run.motor[i], run.sensor[i]) for i in range(k)]
    for f in ("states", "contexts", "version"):
        ref = _cat(run.ests, f)
        np.testing.assert_array_equal(ref, _cat(other, f), err_msg=f"irregular batches: {f}")
        np.testing.assert_array_equal(ref[:k], _cat(ones, f), err_msg=f"learn_one: {f}")
    for what, ests, m in (("irregular batches", other, n), ("learn_one", ones, k)):
        np.testing.assert_allclose(_cat(ests, "surprise"), _cat(run.ests, "surprise")[:m],
                                   rtol=1e-9, atol=1e-12, err_msg=f"{what}: surprise")
    ids_a, pa = _dense_posterior(run.ests)
    ids_b, pb = _dense_posterior(other)
    np.testing.assert_array_equal(ids_a, ids_b, err_msg="irregular batches: context ids")
    np.testing.assert_allclose(pa, pb, rtol=1e-9, atol=1e-12,
                               err_msg="irregular batches: posterior")


def check_snapshots(run: _Run, config: LearnerConfig) -> None:
    cuts = run.cuts()
    assert cuts, "the stream is too short to resume anywhere"
    assert any(run.pending[c] for c in cuts), "no re-clustering pending at any cut"
    for j, cut in enumerate(cuts):
        data = run.snapshot(cut)
        if j == 0:  # once through a file
            with tempfile.TemporaryDirectory() as d:
                path = os.path.join(d, "snap.npz")
                Learner.from_snapshot(data).save(path)
                lr = Learner.load(path)
        else:
            lr = Learner.from_snapshot(data)
        assert lr.config == config
        assert_same_state(run.states[cut], lr.state_dict(), f"snapshot at batch {cut}, loaded")
        stop = cuts[j + 1] if j + 1 < len(cuts) else len(run.sizes)
        i0, i1 = run.start(cut), run.start(stop)
        ests = _feed(lr, run.motor[i0:i1], run.sensor[i0:i1], run.sizes[cut:stop])
        _assert_same_estimates(run.ests[cut:stop], ests, f"resumed at batch {cut}")
        assert lr.pop_events() == [e for ev in run.events[cut:stop] for e in ev], \
            f"resumed at batch {cut}: events differ"
        assert_same_state(run.states[stop], lr.state_dict(),
                          f"resumed at batch {cut}, at batch {stop}")


def _bad_inputs(dm: int, ds: int) -> list[tuple[Any, Any, str]]:
    nan = np.zeros((2, dm))
    nan[1, -1] = np.nan
    inf = np.zeros((2, ds))
    inf[0, 0] = np.inf
    return [
        (np.zeros((3, dm)), np.zeros((4, ds)), "sensor"),  # mismatched lengths
        (nan, np.zeros((2, ds)), "motor"),
        (np.zeros((2, dm)), inf, "sensor"),
        (np.zeros((0, dm)), np.zeros((0, ds)), "empty"),
        (np.zeros(dm), np.zeros(ds), "motor"),  # 1-D: use learn_one
        (np.zeros((2, dm, 1)), np.zeros((2, ds)), "motor"),
        ([["a"] * dm], [[1.0] * ds], "motor"),
        (np.zeros((2, dm + 1)), np.zeros((2, ds)), "motor: dimension changed"),
        (np.zeros((2, dm)), np.zeros((2, ds + 1)), "sensor: dimension changed"),
    ]


def check_bad_input(run: _Run, config: LearnerConfig) -> None:
    dm, ds = run.motor.shape[1], run.sensor.shape[1]
    for cut in run.cuts():
        lr = Learner.from_state(run.states[cut])
        before = lr.state_dict()
        for motor, sensor, field in _bad_inputs(dm, ds):
            try:
                lr.learn_many(motor, sensor)
            except ValueError as exc:
                assert field in str(exc), f"bad input ({field}): message {str(exc)!r}"
            else:
                raise AssertionError(f"bad input ({field}) at batch {cut} was accepted")
            assert_same_state(before, lr.state_dict(), f"after bad input ({field})")
        i0 = run.start(cut)
        n = run.sizes[cut]
        est = lr.learn_many(run.motor[i0:i0 + n], run.sensor[i0:i0 + n])
        _assert_same_estimates(run.ests[cut:cut + 1], [est], f"after bad input, batch {cut}")


def check_input_not_mutated(run: _Run, config: LearnerConfig, motor, sensor) -> None:
    # the reference run was fed read-only arrays (a write would have raised) ...
    assert not run.motor.flags.writeable and not run.sensor.flags.writeable
    # ... equal to the caller's
    np.testing.assert_array_equal(run.motor, np.asarray(motor, dtype=float))
    np.testing.assert_array_equal(run.sensor, np.asarray(sensor, dtype=float))
    m, s = np.array(motor[:500], dtype=float), np.array(sensor[:500], dtype=float)
    m0, s0 = m.copy(), s.copy()
    Learner(config).learn_many(m, s)
    assert m.tobytes() == m0.tobytes() and s.tobytes() == s0.tobytes(), "input was changed"


CHECKS: dict[str, Callable[..., None]] = {
    "determinism": check_determinism,
    "batching": check_batching,
    "snapshots": check_snapshots,
    "bad_input": check_bad_input,
}


def check_learner(config: LearnerConfig, motor, sensor, *, batch: int = 100) -> None:
    """Run every check of this module on the stream ``motor`` (n, dm), ``sensor`` (n, ds)
    with ``config``; AssertionError on the first property that does not hold."""
    run = _Run(config, motor, sensor, batch)
    assert run.learner.version >= 1, "no re-clustering took effect: use a longer stream"
    for check in CHECKS.values():
        check(run, config)
    check_input_not_mutated(run, config, motor, sensor)
