"""Snapshots as bytes and files: npz without pickle, one JSON record, atomic replacement,
errors that name the file."""

import numpy as np
import pytest

from hsmc import Learner, persist


def test_state_dict_round_trip_through_bytes():
    state = {"a": np.arange(5), "b": np.zeros((2, 0)), "meta": {"x": [1, 2], "y": None}}
    back = persist.loads(persist.dumps(state))
    assert back.keys() == state.keys() and back["meta"] == state["meta"]
    np.testing.assert_array_equal(back["a"], state["a"])
    assert back["b"].shape == (2, 0)


@pytest.mark.parametrize("data, message", [
    (b"not a zip", "not a readable hsmc snapshot"),
    (persist.dumps({"a": np.arange(3), "meta": {}})[:40], "not a readable hsmc snapshot"),
])
def test_bad_bytes_raise_value_error(data, message):
    with pytest.raises(ValueError, match=message):
        persist.loads(data)


def test_no_meta_record_and_foreign_format_are_rejected():
    import io

    buf = io.BytesIO()
    np.savez(buf, a=np.arange(3))
    with pytest.raises(ValueError, match="no meta record"):
        persist.loads(buf.getvalue())
    with pytest.raises(ValueError, match="format"):
        Learner.from_snapshot(persist.dumps({"meta": {"format": "something-else"}}))


def test_write_atomic_replaces_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "f.bin"
    persist.write_atomic(path, b"one")
    persist.write_atomic(path, b"two")
    assert path.read_bytes() == b"two" and sorted(p.name for p in tmp_path.iterdir()) == ["f.bin"]


def test_load_names_the_file(tmp_path):
    with pytest.raises(ValueError, match="missing.npz"):
        Learner.load(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"garbage")
    with pytest.raises(ValueError, match="bad.npz.*not a readable"):
        Learner.load(bad)
