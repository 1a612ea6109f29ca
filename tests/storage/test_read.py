"""Reading streams back: whole, by time range, by column, streamed in batches."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from server.storage import ColumnSpec, DataRoot, StorageSchemaError, StreamSchema

TWO = StreamSchema("two", (ColumnSpec("a_rad", "rad"), ColumnSpec("b_nm", "N.m")), 100.0)


@settings(max_examples=50, deadline=None)
@given(
    sizes=st.lists(st.integers(1, 300), min_size=1, max_size=12),
    max_chunk=st.integers(1, 500),
    batch=st.integers(1, 700),
    window=st.tuples(st.floats(-1, 40), st.floats(-1, 40)),
)
def test_stream_reads_equal_what_was_written(tmp_path_factory, sizes, max_chunk, batch, window):
    root = DataRoot(tmp_path_factory.mktemp("read"))
    root.add_participant("H1")
    store = root.create_session("h", "H1", streams=[TWO])
    n = sum(sizes)
    t = np.arange(n) / 100.0
    a, b = np.sin(t), np.cos(t) * 3
    with store.writer(max_chunk_rows=max_chunk) as w:
        i = 0
        for s in sizes:
            w.append_samples("two", t[i : i + s], {"a_rad": a[i : i + s], "b_nm": b[i : i + s]})
            i += s
    got_t, got = store.read_stream("two")
    np.testing.assert_array_equal(got_t, t)
    np.testing.assert_array_equal(got["b_nm"], b)
    parts = list(store.iter_stream("two", batch))
    assert all(p[0].shape[0] == batch for p in parts[:-1]) and 0 < parts[-1][0].shape[0] <= batch
    np.testing.assert_array_equal(np.concatenate([p[1]["a_rad"] for p in parts]), a)
    t0, t1 = sorted(window)
    inside = (t >= t0) & (t <= t1)
    rt, rc = store.read_stream("two", t0, t1, columns=["b_nm"])
    np.testing.assert_array_equal(rt, t[inside])
    np.testing.assert_array_equal(rc["b_nm"], b[inside])
    assert list(rc) == ["b_nm"]


def test_empty_stream_reads_as_empty_arrays(store) -> None:
    t, cols = store.read_stream("emg")
    assert t.shape == (0,) and set(cols) == set(store.streams["emg"].names)
    assert list(store.iter_stream("emg")) == []


def test_unknown_stream_or_column_is_a_clear_error(store) -> None:
    with pytest.raises(StorageSchemaError, match="has no stream 'eeg'"):
        store.read_stream("eeg")
    with pytest.raises(StorageSchemaError, match=r"no column\(s\) \['q_rad'\]"):
        store.read_stream("state", columns=["q_rad"])


def test_stream_schemas_are_validated() -> None:
    with pytest.raises(StorageSchemaError, match="reserved"):
        StreamSchema("events", (ColumnSpec("a", "1"),))
    # A table may not take an index's name (SQLite: "there is already an index named
    # state_ix0" when the session was created with streams "state" and "state_ix0").
    for name in ("state_ix0", "events_ix12", "a_ix1"):
        with pytest.raises(StorageSchemaError, match=f"{name}.*index names"):
            StreamSchema(name, (ColumnSpec("a", "1"),))
    for name in ("state_ix", "ix0", "state_ixa", "state_ix0b"):  # not index names: allowed
        StreamSchema(name, (ColumnSpec("a", "1"),))
    with pytest.raises(StorageSchemaError, match="implicit"):
        StreamSchema("x", (ColumnSpec("t_s", "s"),))
    with pytest.raises(StorageSchemaError, match="duplicate"):
        StreamSchema("x", (ColumnSpec("a", "1"), ColumnSpec("a", "1")))
    with pytest.raises(ValueError, match="stream name"):
        StreamSchema("x; DROP TABLE meta", (ColumnSpec("a", "1"),))


def test_reopened_store_has_declared_units(filled) -> None:
    from server.storage import SessionStore

    again = SessionStore.open(filled.folder)
    assert again.streams["state"].units["k_nm_rad"] == "N.m/rad"
    assert again.streams["emg"].fs_hz == 200.0
    assert again.meta()["participant_code"] == "P01"
    assert set(again.meta()["software"]) >= {"impedance_lab", "python", "numpy", "sqlite"}
