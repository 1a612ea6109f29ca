"""Time-range reads: the same samples as a full read cut to the range, found by index.

The reference is the full read (every chunk in commit order) masked to
t0 <= t_s <= t1, which is what a range read is documented to return.
"""

from __future__ import annotations

import math
import sqlite3

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from server.storage import ColumnSpec, DataRoot, SessionStore, StreamSchema, _read, _sqlite

ONE = StreamSchema("one", (ColumnSpec("k", "1"),), None)
GRID_S = 0.125  # times on a binary grid: exact edges and repeated times are easy to draw


def _cut(store: SessionStore, t0: float | None, t1: float | None) -> tuple[np.ndarray, ...]:
    t, cols = store.read_stream("one")
    keep = np.ones(t.shape[0], dtype=bool)
    if t0 is not None:
        keep &= t >= t0
    if t1 is not None:
        keep &= t <= t1
    return t[keep], cols["k"][keep]


def _session(root: DataRoot, sid: str, batches: list[list[float]], max_chunk: int) -> SessionStore:
    store = root.create_session(sid, "P01", streams=[ONE])
    k = 0
    with store.writer(max_chunk_rows=max_chunk) as w:
        for times in batches:
            t = np.array(times)
            w.append_samples("one", t, {"k": np.arange(k, k + t.shape[0], dtype=float)})
            k += t.shape[0]
    return store


def _assert_range_equals_cut(store: SessionStore, t0: float | None, t1: float | None) -> None:
    want_t, want_k = _cut(store, t0, t1)
    got_t, got = store.read_stream("one", t0, t1)
    np.testing.assert_array_equal(got_t, want_t)
    np.testing.assert_array_equal(got["k"], want_k)  # the sample's number: same order
    parts = list(store.iter_stream("one", 3, t0=t0, t1=t1))
    got_it = np.concatenate([p[1]["k"] for p in parts]) if parts else np.empty(0)
    np.testing.assert_array_equal(got_it, want_k)


grid_time = st.integers(-4, 60).map(lambda i: i * GRID_S)
bound = st.one_of(st.none(), grid_time, grid_time.map(lambda t: t + GRID_S / 3))


@settings(max_examples=40, deadline=None)
@given(
    batches=st.lists(st.lists(grid_time, min_size=1, max_size=15), min_size=1, max_size=8),
    max_chunk=st.integers(1, 12),
    ordered=st.booleans(),
    windows=st.lists(st.tuples(bound, bound), min_size=1, max_size=6),
)
def test_range_reads_equal_the_full_read_cut_to_the_range(
    tmp_path_factory, batches, max_chunk, ordered, windows
) -> None:
    root = DataRoot(tmp_path_factory.mktemp("range"))
    root.add_participant("P01")
    # ordered: one increasing stream (the loop's case); else times in any order within
    # and across chunks, with repeats, so chunks overlap and spans differ.
    if ordered:
        flat = sorted(t for b in batches for t in b)
        sizes = [len(b) for b in batches]
        batches = [flat[sum(sizes[:i]) : sum(sizes[: i + 1])] for i in range(len(sizes))]
    store = _session(root, "h", batches, max_chunk)
    for t0, t1 in windows:  # includes t0 > t1 (empty) and one-sided ranges
        _assert_range_equals_cut(store, t0, t1)


def test_edges_empty_ranges_and_bounds_outside_the_stream(root: DataRoot) -> None:
    times = [[0.0, 0.25, 0.5], [0.75, 1.0], [1.25, 1.5, 1.75, 2.0]]
    store = _session(root, "edges", times, 2)  # chunks [0, .25] [.5, .75] [1, 1.25] ...
    for t0, t1 in [
        (0.5, 0.75),  # exactly one chunk's first and last sample
        (0.25, 0.5),  # the last sample of one chunk and the first of the next
        (1.0, 1.0),  # a single sample
        (0.3, 0.4),  # between samples: empty
        (1.0, 0.5),  # t0 > t1: empty
        (-5.0, -1.0),  # before the stream
        (2.5, 9.0),  # after it
        (-math.inf, math.inf),
        (None, 0.6),
        (0.6, None),
        (math.nan, 1.0),  # NaN selects nothing (it compares false)
    ]:
        _assert_range_equals_cut(store, t0, t1)
    assert store.read_stream("one", 0.3, 0.4)[0].shape == (0,)


def test_empty_stream_range_read_is_empty(root: DataRoot) -> None:
    store = root.create_session("empty", "P01", streams=[ONE])
    t, cols = store.read_stream("one", 0.0, 1.0)
    assert t.shape == (0,) and cols["k"].shape == (0,)


def test_a_chunk_spanning_the_session_is_found_from_any_window(root: DataRoot) -> None:
    # One batch written late with times from the start to the end (a long span): every
    # window must still see its samples, though the chunk starts long before it.
    ordered = [[i * 0.25 for i in range(j, j + 4)] for j in range(0, 40, 4)]
    store = _session(root, "span", [*ordered, [9.9, 0.1, 5.05]], 4)
    for t0, t1 in [(0.0, 0.2), (5.0, 5.1), (9.8, 10.0), (5.05, 5.05)]:
        _assert_range_equals_cut(store, t0, t1)
    assert 5.05 in store.read_stream("one", 5.0, 5.1)[0]


def test_a_range_read_selects_by_index_and_only_overlapping_chunks(root: DataRoot) -> None:
    store = _session(
        root, "plan", [[i / 100 for i in range(j, j + 10)] for j in range(0, 1000, 10)], 10
    )
    with sqlite3.connect(store.db_path) as conn:
        # 100 chunks of 0.09 s; [2.0, 2.25] overlaps chunks 21..23 (seq is 1-based)
        assert _read._overlapping_seqs(conn, "one", 2.0, 2.25) == [21, 22, 23]
        assert _read._overlapping_seqs(conn, "one", 2.095, 2.099) == []  # between chunks
        sql = "EXPLAIN QUERY PLAN " + _read.overlap_sql("one")
        plan = " ".join(r[3] for r in conn.execute(sql, (2.0, 2.25)))
    assert "SEARCH one USING INDEX one_ix0 (t0_s>? AND t0_s<?)" in plan, plan
    assert "SEARCH one USING INDEX one_ix2" in plan, plan  # the span: one lookup
    assert "SCAN" not in plan, plan


def _drop_span_index(store: SessionStore) -> None:
    """Make ``store`` what an earlier version stored: the chunk tables without ``_ix2``."""
    with sqlite3.connect(store.db_path) as conn:
        for name in store.streams:
            conn.execute(f"DROP INDEX {name}_ix2")


def _chunk_rows(store: SessionStore) -> dict[str, list[tuple]]:
    with sqlite3.connect(store.db_path) as conn:
        return {
            n: conn.execute(f"SELECT * FROM {n} ORDER BY seq").fetchall() for n in store.streams
        }


def _indexes(store: SessionStore) -> set[str]:
    with sqlite3.connect(store.db_path) as conn:
        return {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='index'")}


def test_a_session_stored_before_the_span_index_gets_it_on_open(filled: SessionStore) -> None:
    before = _chunk_rows(filled)
    full = filled.read_stream("state")
    window = filled.read_stream("state", 0.4, 0.9)
    _drop_span_index(filled)
    assert "state_ix2" not in _indexes(filled)
    again = SessionStore.open(filled.folder)
    assert {f"{n}_ix2" for n in again.streams} <= _indexes(again)
    assert _chunk_rows(again) == before  # nothing stored changed
    assert again.integrity_check() == "ok"
    for got, want in ((again.read_stream("state"), full),
                      (again.read_stream("state", 0.4, 0.9), window)):  # fmt: skip
        np.testing.assert_array_equal(got[0], want[0])
        for k in want[1]:
            np.testing.assert_array_equal(got[1][k], want[1][k])
    SessionStore.open(filled.folder)  # a second open has nothing to add
    assert _chunk_rows(again) == before


def test_without_the_span_index_range_reads_are_the_same(
    filled: SessionStore, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A session from before the index that cannot be written (read-only media): the
    # span subquery then reads the chunk rows instead of the index, with the same result.
    window = filled.read_stream("state", 0.4, 0.9)
    _drop_span_index(filled)
    monkeypatch.setattr("server.storage._store.add_indexes", lambda db, stmts: False)
    old = SessionStore.open(filled.folder)
    assert "state_ix2" not in _indexes(old)
    got = old.read_stream("state", 0.4, 0.9)
    np.testing.assert_array_equal(got[0], window[0])
    for k in window[1]:
        np.testing.assert_array_equal(got[1][k], window[1][k])


def test_adding_indexes_that_fail_changes_nothing(filled: SessionStore) -> None:
    before = _chunk_rows(filled)
    _drop_span_index(filled)
    stmts = _sqlite.missing_stream_indexes(sqlite3.connect(filled.db_path), filled.streams)
    assert len(stmts) == len(filled.streams)
    # the first statement would succeed; the bad second one rolls the whole step back
    assert not _sqlite.add_indexes(filled.db_path, [stmts[0], "CREATE INDEX x ON nowhere (a)"])
    assert not {f"{n}_ix2" for n in filled.streams} & _indexes(filled)
    assert _sqlite.add_indexes(filled.db_path, stmts)
    assert {f"{n}_ix2" for n in filled.streams} <= _indexes(filled)
    assert _chunk_rows(filled) == before
