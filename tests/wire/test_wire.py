"""Wire codecs: protobuf and JSON round trips, agreement with the protobuf runtime, and a
clear ValueError for every kind of malformed payload."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from google.protobuf import descriptor_pb2

from hsmc import wire
from hsmc.types import SampleBatch, TruthBatch


def _batch(n: int = 5, dm: int = 1, ds: int = 2) -> SampleBatch:
    rng = np.random.default_rng(0)
    return SampleBatch(
        seq=np.arange(10, 10 + n, dtype=np.int64),
        t=np.arange(n) * 0.01,
        motor=rng.normal(size=(n, dm)),
        sensor=rng.normal(size=(n, ds)),
    )


def _est(n: int) -> SimpleNamespace:
    post = np.tile([0.25, 0.75], (n, 1))
    return SimpleNamespace(
        states=np.arange(n, dtype=np.int64),
        contexts=np.column_stack([np.full(n, 3), np.full(n, -1)]).astype(np.int64),
        posterior=post,
        context_ids=np.array([3, 8], dtype=np.int64),
        surprise=np.linspace(1.0, 2.0, n),
    )


@pytest.mark.parametrize("enc", [wire.SAMPLES_PROTOBUF, wire.JSON_ENCODING])
@pytest.mark.parametrize("n", [1, 7])
def test_samples_round_trip(enc: str, n: int) -> None:
    b = _batch(n)
    out = wire.decode_samples(wire.encode_samples(b, enc), enc)
    np.testing.assert_array_equal(out.seq, b.seq)
    np.testing.assert_array_equal(out.t, b.t)
    np.testing.assert_array_equal(out.motor, b.motor)
    np.testing.assert_array_equal(out.sensor, b.sensor)


def test_protobuf_bytes_match_the_runtime() -> None:
    """Our fast codec writes what the protobuf runtime writes, and each reads the other."""
    b = _batch(4, dm=2, ds=3)
    cls = wire.message_class("hsmc.SampleBatch")
    ref = cls(
        seq=b.seq.tolist(),
        t=b.t.tolist(),
        motor_dim=2,
        motor=b.motor.ravel().tolist(),
        sensor_dim=3,
        sensor=b.sensor.ravel().tolist(),
    )
    ours = wire.encode_samples(b, wire.SAMPLES_PROTOBUF)
    assert ours == ref.SerializeToString()
    parsed = cls.FromString(ours)
    assert list(parsed.seq) == b.seq.tolist() and parsed.sensor_dim == 3


def test_protobuf_unpacked_input_falls_back_to_runtime() -> None:
    cls = wire.message_class("hsmc.SampleBatch")
    m = cls(seq=[1, 2], t=[0.0, 0.1], motor_dim=1, motor=[0.5, 0.6], sensor_dim=1, sensor=[1, 2])
    # two messages concatenated = each repeated field split in two chunks (valid protobuf)
    half1 = cls(seq=[1], t=[0.0], motor_dim=1, motor=[0.5], sensor_dim=1, sensor=[1])
    half2 = cls(seq=[2], t=[0.1], motor_dim=1, motor=[0.6], sensor_dim=1, sensor=[2])
    payload = half1.SerializeToString() + half2.SerializeToString()
    assert cls.FromString(payload) == m
    out = wire.decode_samples(payload, wire.SAMPLES_PROTOBUF)
    np.testing.assert_array_equal(out.seq, [1, 2])
    np.testing.assert_array_equal(out.motor[:, 0], [0.5, 0.6])


def test_json_field_names_single_and_batch() -> None:
    one = wire.decode_samples(
        b'{"seq": 7, "t": 0.07, "motor": [0.12], "sensor": [1.93]}', "application/json"
    )
    assert one.seq.tolist() == [7] and one.motor.shape == (1, 1) and one.sensor[0, 0] == 1.93
    many = wire.decode_samples(
        b'{"seq": [1, 2], "t": [0, 0.01], "motor": [[0.1], [0.2]], "sensor": [[1], [2]]}',
        "zenoh/bytes",  # untyped, as zenoh's example programs send: sniffed as JSON
    )
    assert many.seq.tolist() == [1, 2] and many.sensor.shape == (2, 1)


@pytest.mark.parametrize("enc", [wire.ESTIMATES_PROTOBUF, wire.JSON_ENCODING])
@pytest.mark.parametrize("n", [1, 3])
def test_estimates_round_trip(enc: str, n: int) -> None:
    b = _batch(n)
    e = _est(n)
    payload = wire.encode_estimates(b, e, enc)
    out = wire.decode_estimates(payload, enc)
    np.testing.assert_array_equal(out["seq"], b.seq)
    np.testing.assert_array_equal(out["state"], e.states)
    np.testing.assert_array_equal(out["contexts"], e.contexts)
    np.testing.assert_array_equal(out["context_ids"], e.context_ids)
    np.testing.assert_allclose(out["posterior"], e.posterior)
    np.testing.assert_allclose(out["surprise"], e.surprise)
    if enc == wire.JSON_ENCODING:
        obj = json.loads(payload)
        assert set(obj) == {"seq", "t", "state", "contexts", "posterior", "surprise"}
        first = obj if n == 1 else {k: v[0] for k, v in obj.items()}
        assert first["posterior"] == {"3": 0.25, "8": 0.75}
        assert first["contexts"] == [3, -1]


def test_truth_and_event_round_trip() -> None:
    tr = TruthBatch(np.arange(3), np.array([0, 2, -1]), np.ones(3), np.zeros(3))
    for enc in (wire.TRUTH_PROTOBUF, wire.JSON_ENCODING):
        out = wire.decode_truth(wire.encode_truth(tr, enc), enc)
        np.testing.assert_array_equal(out.config, tr.config)
    ev = {"kind": "recluster", "sample": 1200, "levels": [3, 1], "x": np.float64(0.5)}
    for enc in (wire.EVENT_PROTOBUF, wire.JSON_ENCODING):
        back = wire.decode_event(wire.encode_event(ev, enc), enc)
        assert back == {"kind": "recluster", "sample": 1200, "levels": [3, 1], "x": 0.5}
    ev_msg = wire.message_class("hsmc.Event").FromString(wire.encode_event(ev, wire.EVENT_PROTOBUF))
    assert ev_msg.kind == "recluster" and ev_msg.sample == 1200


def test_file_descriptor_set() -> None:
    fds = descriptor_pb2.FileDescriptorSet.FromString(wire.file_descriptor_set("hsmc.Event"))
    names = {m.name for f in fds.file for m in f.message_type}
    assert fds.file[0].package == "hsmc"
    assert names == {"SampleBatch", "TruthBatch", "EstimateBatch", "Event"}
    with pytest.raises(ValueError):
        wire.file_descriptor_set("hsmc.Nope")


BAD_JSON = [
    (b"{not json", "bad JSON"),
    (b"[1, 2]", "expected an object"),
    (b'{"seq": 1, "t": 0, "motor": [0.1]}', "missing field 'sensor'"),
    (b'{"seq": 1, "t": 0, "motor": [NaN], "sensor": [1]}', "non-finite"),
    (b'{"seq": 1, "t": 0, "motor": ["a"], "sensor": [1]}', "expected numbers"),
    (b'{"seq": 1.5, "t": 0, "motor": [0], "sensor": [1]}', "integers"),
    (b'{"seq": [1, 2], "t": [0, 1], "motor": [[0], [1]], "sensor": [[1]]}', "1 entries"),
    (b'{"seq": [1, 2], "t": [0, 1], "motor": [[0], [1, 2]], "sensor": [1, 2]}', "numbers"),
    (b'{"seq": [], "t": [], "motor": [], "sensor": []}', "empty batch"),
    (b'{"seq": 1, "t": 0, "motor": [], "sensor": [1]}', "dimension 0"),
    (b"\xff\xfe", "bad JSON"),
]


@pytest.mark.parametrize("payload,reason", BAD_JSON)
def test_malformed_json_raises_value_error(payload: bytes, reason: str) -> None:
    with pytest.raises(ValueError, match=reason):
        wire.decode_samples(payload, wire.JSON_ENCODING)


def test_malformed_protobuf_and_encodings() -> None:
    good = wire.encode_samples(_batch(3), wire.SAMPLES_PROTOBUF)
    with pytest.raises(ValueError, match="truncated"):
        wire.decode_samples(good[:-5], wire.SAMPLES_PROTOBUF)
    with pytest.raises(ValueError, match="wrong schema"):
        wire.decode_samples(good, "application/protobuf;hsmc.TruthBatch")
    with pytest.raises(ValueError, match="unsupported encoding"):
        wire.decode_samples(good, "image/png")
    with pytest.raises(ValueError, match="unsupported encoding"):
        wire.decode_samples(good, "zenoh/bytes")  # untyped binary: not sniffable
    nan = SampleBatch(np.arange(2), np.zeros(2), np.array([[0.0], [np.nan]]), np.ones((2, 1)))
    with pytest.raises(ValueError, match="non-finite"):
        wire.decode_samples(wire.encode_samples(nan, wire.SAMPLES_PROTOBUF), wire.SAMPLES_PROTOBUF)
    short = wire.proto.encode_fields(
        "SampleBatch",
        {
            "seq": [1, 2],
            "t": [0, 0],
            "motor_dim": 1,
            "motor": [1.0],
            "sensor_dim": 1,
            "sensor": [1.0, 2.0],
        },
    )
    with pytest.raises(ValueError, match="1 values for 2x1"):
        wire.decode_samples(short, wire.SAMPLES_PROTOBUF)
    with pytest.raises(ValueError, match="oversize"):
        wire.decode_samples(b"{" + b" " * wire.MAX_PAYLOAD_BYTES, wire.JSON_ENCODING)
    rng = np.random.default_rng(1)
    for _ in range(200):  # random garbage never escapes as anything but ValueError
        junk = rng.bytes(int(rng.integers(1, 64)))
        try:
            wire.decode_samples(junk, wire.SAMPLES_PROTOBUF)
        except ValueError:
            pass


@pytest.mark.parametrize("enc", [wire.JSON_ENCODING, wire.SAMPLES_PROTOBUF])
@pytest.mark.parametrize("n", [1, 4])
def test_change_channels_are_declared_round_trip_and_are_checked(enc, n):
    """A publisher may say which sensor channels are rates a command accelerates; saying
    nothing is (); a channel the sensor does not have, a repeat or junk is one error."""
    import dataclasses

    b = dataclasses.replace(_batch(n), change_channels=(1,))
    assert wire.decode_samples(wire.encode_samples(b, enc), enc).change_channels == (1,)
    assert wire.decode_samples(wire.encode_samples(_batch(n), enc), enc).change_channels == ()
    for bad in ((5,), (1, 1)):
        wrong = dataclasses.replace(_batch(n), change_channels=bad)
        with pytest.raises(ValueError, match="change_channels"):
            wire.decode_samples(wire.encode_samples(wrong, enc), enc)
    base = b'{"seq": 1, "t": 0, "motor": [1], "sensor": [2, 3], "change_channels": X}'
    unsaid = wire.decode_samples(base.replace(b"X", b"null"), wire.JSON_ENCODING)
    assert unsaid.change_channels == ()
    for junk in (b"1", b'["1"]', b"[true]", b"[-1]", b"[0.5]"):
        with pytest.raises(ValueError, match="change_channels"):
            wire.decode_samples(base.replace(b"X", junk), wire.JSON_ENCODING)


@pytest.mark.parametrize("enc", [wire.JSON_ENCODING, wire.SAMPLES_PROTOBUF])
@pytest.mark.parametrize("n", [1, 4])
def test_motor_kind_is_declared_round_trips_and_is_checked(enc, n):
    """A publisher may say what its motor channel is; saying nothing stays ""; anything
    else is one clear error."""
    import dataclasses

    b = dataclasses.replace(_batch(n), motor_kind="command")
    assert wire.decode_samples(wire.encode_samples(b, enc), enc).motor_kind == "command"
    assert wire.decode_samples(wire.encode_samples(_batch(n), enc), enc).motor_kind == ""
    null = b'{"seq": 1, "t": 0, "motor": [1], "sensor": [2], "motor_kind": null}'
    assert wire.decode_samples(null, wire.JSON_ENCODING).motor_kind == ""
    for junk in (b"5", b'["command"]', b'{"a": 1}'):
        with pytest.raises(ValueError, match="motor_kind"):
            wire.decode_samples(null.replace(b"null", junk), wire.JSON_ENCODING)
    bad = dataclasses.replace(_batch(n), motor_kind="torque")
    with pytest.raises(ValueError, match="motor_kind"):
        wire.decode_samples(wire.encode_samples(bad, enc), enc)


@pytest.mark.parametrize("n", [1, 200])  # a single sample is checked in Python, a batch by numpy
def test_out_of_range_values_are_refused_at_every_size(n: int) -> None:
    def refused(batch: SampleBatch, what: str) -> None:
        raw = wire.encode_samples(batch, wire.SAMPLES_PROTOBUF)
        with pytest.raises(ValueError, match=what):
            wire.decode_samples(raw, wire.SAMPLES_PROTOBUF)

    b = _batch(n, dm=2, ds=3)
    for field, bad in (("motor", np.inf), ("sensor", -np.inf), ("t", np.nan)):
        arr = getattr(b, field).copy()
        arr.flat[-1] = bad
        refused(SampleBatch(**{**vars(b), field: arr}), f"field '{field}': non-finite")
    for seq in (-1, 2**53):
        arr = b.seq.copy()
        arr[-1] = seq
        refused(SampleBatch(**{**vars(b), "seq": arr}), "field 'seq'")
    out = wire.decode_samples(wire.encode_samples(b, wire.SAMPLES_PROTOBUF), wire.SAMPLES_PROTOBUF)
    np.testing.assert_array_equal(out.sensor, b.sensor)


@pytest.mark.parametrize("n", [1, 3, 40])  # array lengths under and over 128 bytes
def test_estimates_match_the_runtime(n: int) -> None:
    """The encoder's table of tags and one-byte lengths writes what the runtime writes."""
    b, est = _batch(n), _est(n)
    ours = wire.encode_estimates(b, est, wire.ESTIMATES_PROTOBUF)
    cls = wire.message_class("hsmc.EstimateBatch")
    ref = cls(seq=b.seq.tolist(), t=b.t.tolist(), state=est.states.tolist(), n_levels=2,
              contexts=est.contexts.ravel().tolist(), context_ids=est.context_ids.tolist(),
              posterior=est.posterior.ravel().tolist(), surprise=est.surprise.tolist())
    assert ours == ref.SerializeToString()
    back = wire.decode_estimates(ours, wire.ESTIMATES_PROTOBUF)
    np.testing.assert_array_equal(back["posterior"].reshape(n, 2), est.posterior)
