"""SessionWriter.append_rows: row blocks of several streams in one call store exactly
what append_samples stores, are checked before anything is queued, and are dropped
as one when the queue is full."""

from __future__ import annotations

import sqlite3

import numpy as np
import pytest

from server.storage import SAMPLES_DROPPED, SessionStore, StorageSchemaError
from server.storage._writer import all_finite

from .conftest import state_rows


def _chunks(store: SessionStore, stream: str) -> list[tuple[bytes, bytes]]:
    with sqlite3.connect(store.db_path) as conn:
        return conn.execute(f"SELECT t_blob, data_blob FROM {stream} ORDER BY t0_s").fetchall()


def test_blocks_store_the_bytes_of_column_dicts(root) -> None:
    t = np.arange(3000) / 1000.0
    by_cols = root.create_session("cols", "P01")
    by_rows = root.create_session("rows", "P01")
    cols = state_rows(by_cols, t)
    names = by_cols.streams["state"].names
    rows = np.column_stack([cols[n] for n in names])  # (n, columns) in schema order
    emg_names = by_cols.streams["emg"].names
    emg = np.random.default_rng(2).integers(-128, 128, (600, len(emg_names))).astype(float)
    t_emg = np.arange(600) / 200.0
    # Queued with the thread stopped, so each session is one commit of one chunk per
    # stream: the chunk blobs themselves must be equal, not only what read_stream joins.
    with by_cols.writer(start=False) as w:
        for i in range(0, 3000, 48):
            w.append_samples("state", t[i : i + 48], {n: cols[n][i : i + 48] for n in names})
        for i in range(0, 600, 10):
            part = emg[i : i + 10]
            w.append_samples("emg", t_emg[i : i + 10], dict(zip(emg_names, part.T, strict=True)))
    with by_rows.writer(start=False) as w:
        for i, j in zip(range(0, 3000, 48), range(0, 600, 10), strict=False):
            batches = [("state", t[i : i + 48].copy(), rows[i : i + 48].copy())]
            batches.append(("emg", t_emg[j : j + 10].copy(), emg[j : j + 10].copy()))
            assert w.append_rows(batches)
        for i in range(len(range(0, 600, 10)) * 48, 3000, 48):
            assert w.append_rows([("state", t[i : i + 48].copy(), rows[i : i + 48].copy())])
    for stream in ("state", "emg"):
        assert _chunks(by_rows, stream) == _chunks(by_cols, stream)
        assert len(_chunks(by_rows, stream)) == 1
    got_t, got = by_rows.read_stream("state")
    np.testing.assert_array_equal(got_t, t)
    for n in names:
        np.testing.assert_array_equal(got[n], cols[n])


@pytest.mark.parametrize(
    ("batch", "message"),
    [
        (("nope", np.zeros(1), np.zeros((1, 8))), "unknown stream 'nope'"),
        (("features", [0.0], np.zeros((1, 8))), "'features': t_s must be float64"),
        (("features", np.zeros(1, np.float32), np.zeros((1, 8))), "t_s must be float64"),
        (("features", np.array([0.0, np.nan]), np.zeros((2, 8))), "t_s must be finite"),
        (("features", np.array([np.inf]), np.zeros((1, 8))), "t_s must be finite"),
        (("features", np.zeros(2), np.zeros((2, 7))), r"rows must be float64 of shape \(2, 8\)"),
        (("features", np.zeros(2), np.zeros((8, 2))), r"shape \(2, 8\), got float64 \(8, 2\)"),
        (("features", np.zeros(1), np.zeros((1, 8), np.float32)), "got float32"),
        (("features", np.zeros(1), [[0.0] * 8]), r"got list \(1, 8\)"),
    ],
)
def test_a_bad_block_is_named_and_nothing_of_the_call_is_queued(store, batch, message) -> None:
    good = ("emg", np.zeros(2), np.zeros((2, 8)))
    with store.writer() as w:
        with pytest.raises(StorageSchemaError, match=message):
            w.append_rows([good, batch])
        assert w.backlog == 0
    assert store.stream_rows("emg") == 0


def test_a_full_queue_drops_the_whole_call_and_counts_each_block(store) -> None:
    w = store.writer(queue_batches=2, start=False)
    batch = [("emg", np.zeros(3), np.ones((3, 8))), ("features", np.zeros(1), np.ones((1, 8)))]
    assert [w.append_rows(batch) for _ in range(4)] == [True, True, False, False]
    assert (w.stats().dropped_batches, w.stats().dropped_rows) == (4, 8)
    w.start()
    w.close()
    assert (store.stream_rows("emg"), store.stream_rows("features")) == (6, 2)
    (ev,) = store.events(SAMPLES_DROPPED)
    assert ev.payload["batches_total"] == 4 and ev.payload["rows_total"] == 8


def test_all_finite_decides_exactly_where_the_sum_of_squares_overflows() -> None:
    with np.errstate(over="ignore"):  # numpy warns of the overflow in x @ x
        assert all_finite(np.array([1e200, -1e200]))  # x @ x is inf: the element check decides
        assert not all_finite(np.array([1e200, np.nan]))
    assert all_finite(np.zeros(0))
    assert not all_finite(np.array([0.0, -np.inf]))
    assert not all_finite(np.array([np.inf, -np.inf]))
    assert all_finite(np.arange(10.0)[::3])  # strided views too
