"""Fuzzing the decoders, the snapshot loader and the file commands with a fixed seed:
every damaged input gives a ValueError (or a clean result), never another exception, a
crash or a hang. ``HSMC_FUZZ=long`` (``make fuzz``) runs many more cases."""

from __future__ import annotations

import io
import json
import os
import random
import zipfile

import numpy as np
import pytest

from hsmc import persist, wire
from hsmc.core.learner import Learner
from hsmc.sim.wall import WallWorld, preset
from hsmc.types import SampleBatch, TruthBatch

LONG = os.environ.get("HSMC_FUZZ") == "long"
N_SNAP = 3000 if LONG else 300
N_WIRE = 20000 if LONG else 600

SMALL = dict(n_prototypes=24, warmup=200, block=50, window=1500, first_recluster=400,
             recluster_every=600, apply_delay=100, k_max=6, memory=8)


def _stream(n: int, seed: int = 0):
    return WallWorld(preset("translate5"), seed=seed).step(n)


@pytest.fixture(scope="module")
def snapshots() -> list[dict]:
    """Real states: one with a partition, one with a pending re-clustering, one warming up."""
    c = _stream(3000)
    out = []
    lr = Learner(**SMALL)
    lr.learn_many(c.motor[:150], c.sensor[:150])
    out.append(lr.state_dict())
    lr = Learner(**SMALL)
    for i in range(0, 3000, 50):
        lr.learn_many(c.motor[i:i + 50], c.sensor[i:i + 50])
        if lr.pending is not None and lr.partition is not None and len(out) == 1:
            out.append(lr.state_dict())
    out.append(lr.state_dict())
    assert any(s["meta"]["pending"] for s in out) and any(s["meta"]["partition"] for s in out)
    return out


_ODD = [None, "x", -1, 0, 1, 2**63, -(2**63), 1e308, float("nan"), True, [], {}, [1, 2],
        10**400 if False else 2**70]


LAST: list[str] = [""]  # the last tampering, for a failure message


def _tamper(state: dict, rng: random.Random) -> dict:
    st = {k: (np.array(v, copy=True) if k != "meta" else json.loads(json.dumps(v)))
          for k, v in state.items()}
    arrays = [k for k in st if k != "meta"]
    op = rng.randrange(10)
    if op <= 1:  # a meta field
        meta = st["meta"]
        targets = [("meta", k) for k in meta] + [
            (sub, k) for sub in ("pending", "partition") if isinstance(meta.get(sub), dict)
            for k in meta[sub]]
        where, k = rng.choice(targets)
        holder = meta if where == "meta" else meta[where]
        if rng.random() < 0.15:
            del holder[k]
            LAST[0] = f"del {where}.{k}"
        else:
            holder[k] = rng.choice(_ODD)
            LAST[0] = f"{where}.{k} = {holder[k]!r}"
        return st
    k = rng.choice(arrays)
    a = st[k]
    LAST[0] = f"op {op} on {k}"
    if op == 2:
        del st[k]
    elif op == 3 and a.size:  # shorter / longer along an axis
        ax = rng.randrange(a.ndim) if a.ndim else 0
        if a.ndim:
            st[k] = np.delete(a, -1, axis=ax) if rng.random() < 0.5 else np.concatenate(
                [a, a.take([0], axis=ax)], axis=ax)
    elif op == 4 and a.size:  # one bad value
        flat = a.reshape(-1).copy()
        i = rng.randrange(flat.size)
        if flat.dtype.kind == "f":
            flat[i] = rng.choice([np.nan, np.inf, -1e300, 1e300, -1.0, 2.0])
        else:
            flat[i] = rng.choice([-2, -1, 2**40, 2**62, a.max() + 1 if a.size else 1])
        st[k] = flat.reshape(a.shape)
    elif op == 5:
        st[k] = a.astype(rng.choice([np.float32, np.int32, np.bool_, "U3"]))
    elif op == 6:
        st[k] = a.reshape(-1) if a.ndim != 1 else a.reshape(1, -1)
    elif op == 7:
        st[k] = np.zeros((0,) * max(a.ndim, 1), dtype=a.dtype)
    elif op == 8:  # swap two arrays of the same kind
        other = rng.choice(arrays)
        st[k], st[other] = st[other], st[k]
    else:
        st[k] = np.full(a.shape, rng.choice([-1, 0, 1, 10**6]), dtype=a.dtype)
    return st


def _check_loads_or_refuses(data: bytes, c) -> str:
    try:
        lr = Learner.from_snapshot(data)
    except ValueError:
        return "refused"
    # a clean load must then learn without error (and never stall)
    lr.learn_many(c.motor, c.sensor)
    lr.pop_events()
    return "loaded"


def test_tampered_snapshots_refused_or_usable(snapshots):
    rng = random.Random(11)
    c = _stream(200, seed=3)
    seen = {"refused": 0, "loaded": 0}
    for i in range(N_SNAP):
        base = snapshots[i % len(snapshots)]
        st = _tamper(base, rng)
        try:
            data = persist.dumps(st)
        except (TypeError, ValueError):
            continue
        seen[_check_loads_or_refuses(data, c)] += 1
    assert seen["refused"] > N_SNAP // 3, seen


def test_damaged_snapshot_bytes(snapshots):
    rng = random.Random(12)
    c = _stream(200, seed=3)
    data = persist.dumps(snapshots[-1])
    for i in range(N_SNAP // 3):
        b = bytearray(data)
        if i % 3 == 0:
            b = b[: rng.randrange(len(b))]  # truncated
        else:
            for _ in range(rng.randint(1, 8)):
                b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
        _check_loads_or_refuses(bytes(b), c)


def test_zip_bomb_snapshot_refused():
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("meta.npy", b"\0" * (1 << 20))
        info = zf.infolist()[0]
    data = bytearray(buf.getvalue())
    # declare a 100 GB entry in the central directory
    cd = data.rfind(b"PK\x01\x02")
    data[cd + 24: cd + 28] = (0xFFFFFFF0).to_bytes(4, "little")
    assert info.file_size == 1 << 20
    with pytest.raises(ValueError):
        Learner.from_snapshot(bytes(data))


def test_alpha_shorter_than_contexts_is_refused(snapshots):
    st = dict(next(s for s in snapshots if s["meta"]["partition"]))
    st["alpha"] = st["alpha"][:-1]
    with pytest.raises(ValueError, match="alpha"):
        Learner.from_state(st)


def test_interval_zero_is_refused(snapshots):
    st = dict(snapshots[-1])
    st["meta"] = {**st["meta"], "interval": 0}
    with pytest.raises(ValueError, match="interval"):
        Learner.from_state(st)


# -- the wire decoders -------------------------------------------------------------------
def _valid_payloads() -> list[tuple[bytes, str, str]]:
    c = _stream(20)
    b = SampleBatch(c.seq, c.t, c.motor, c.sensor)
    t = TruthBatch(c.seq, c.config, c.d, c.phi)
    one = SampleBatch(c.seq[:1], c.t[:1], c.motor[:1], c.sensor[:1])
    return [
        (wire.encode_samples(b), wire.SAMPLES_PROTOBUF, "samples"),
        (wire.encode_samples(b, wire.JSON_ENCODING), wire.JSON_ENCODING, "samples"),
        (wire.encode_samples(one, wire.JSON_ENCODING), "zenoh/bytes", "samples"),
        (wire.encode_truth(t), wire.TRUTH_PROTOBUF, "truth"),
        (wire.encode_truth(t, wire.JSON_ENCODING), wire.JSON_ENCODING, "truth"),
        (wire.encode_event({"kind": "gap", "sample": 3}), wire.JSON_ENCODING, "event"),
    ]


_JSON_ATOMS = [b"1e400", b"-0", b"1" * 500, b"true", b"null", b'"1.5"', b"[]", b"{}",
               b"[" * 5000 + b"]" * 5000, b"NaN", b"Infinity", b"9223372036854775808",
               b"-9223372036854775809", b"1e300", b"[1,[2]]", b'{"a":1}', b"0.5"]


def _mutate(payload: bytes, enc: str, rng: random.Random) -> bytes:
    op = rng.randrange(5)
    b = bytearray(payload)
    if op == 0 and b:
        for _ in range(rng.randint(1, 6)):
            b[rng.randrange(len(b))] = rng.randrange(256)
    elif op == 1 and b:
        b = b[: rng.randrange(len(b))]
    elif op == 2 and enc != wire.SAMPLES_PROTOBUF and b.startswith(b"{"):
        obj = json.loads(payload)
        k = rng.choice(list(obj))
        obj[k] = "@@"
        text = json.dumps(obj).replace('"@@"', rng.choice(_JSON_ATOMS).decode())
        b = bytearray(text.encode())
    elif op == 3:
        b = bytearray(payload.decode("latin-1").encode("utf-16")) if rng.random() < 0.5 \
            else bytearray(rng.randbytes(rng.randrange(64)))
    else:
        b += rng.randbytes(rng.randrange(1, 16))
    return bytes(b)


DECODE = {"samples": wire.decode_samples, "truth": wire.decode_truth,
          "event": wire.decode_event}


def test_decoders_raise_only_valueerror():
    rng = random.Random(13)
    valid = _valid_payloads()
    for i in range(N_WIRE):
        payload, enc, kind = valid[i % len(valid)]
        bad = _mutate(payload, enc, rng)
        try:
            DECODE[kind](bad, enc)
        except ValueError:
            pass


def test_estimate_decoder_raises_only_valueerror():
    rng = random.Random(14)
    c = _stream(10)
    b = SampleBatch(c.seq, c.t, c.motor, c.sensor)
    lr = Learner(**SMALL)
    est = lr.learn_many(c.motor, c.sensor)
    for enc in (wire.ESTIMATES_PROTOBUF, wire.JSON_ENCODING):
        payload = wire.encode_estimates(b, est, enc)
        for _ in range(N_WIRE // 6):
            try:
                wire.decode_estimates(_mutate(payload, enc, rng), enc)
            except ValueError:
                pass
