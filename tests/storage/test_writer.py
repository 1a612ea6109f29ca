"""SessionWriter: samples round-trip, durable records, rejected input, overflow accounting."""

from __future__ import annotations

import hashlib
import json
import queue
import sqlite3

import numpy as np
import pytest

from server.storage import (
    SAMPLES_DROPPED,
    TRIAL_END,
    TRIAL_START,
    WRITER_CLOSE,
    WRITER_OPEN,
    Answer,
    DuplicateAnswerError,
    Model,
    SessionStore,
    StorageSchemaError,
    StorageWriterError,
    Trial,
)
from server.storage._committer import Committer
from server.storage._sql_write import Statement, insert_sql

from .conftest import state_rows


def _answer(item: str, value: str = "good", occasion: int = 0) -> Answer:
    return Answer(
        "post",
        0,
        item,
        value,
        0,
        "2026-03-01T09:00:00+00:00",
        "2026-03-01T09:00:10+00:00",
        occasion,
    )


def test_samples_round_trip_exactly_across_commits(store: SessionStore) -> None:
    t = np.arange(5000) / 1000.0
    cols = state_rows(store, t)
    with store.writer(max_chunk_rows=700) as w:
        for i in range(0, 5000, 37):  # uneven batches, several chunks
            assert w.append_samples(
                "state", t[i : i + 37], {k: v[i : i + 37] for k, v in cols.items()}
            )
    got_t, got = store.read_stream("state")
    np.testing.assert_array_equal(got_t, t)
    for name, values in cols.items():
        np.testing.assert_array_equal(got[name], values)  # NaN == NaN here
    assert store.stream_rows("state") == 5000


def test_single_rows_and_scalars_are_accepted(store: SessionStore) -> None:
    names = store.streams["emg"].names
    with store.writer() as w:
        for k in range(10):
            w.append_samples("emg", k / 200, {n: float(k) for n in names})
    t, cols = store.read_stream("emg")
    np.testing.assert_array_equal(t, np.arange(10) / 200)
    np.testing.assert_array_equal(cols["emg_3"], np.arange(10.0))


def test_caller_buffers_may_be_reused_after_the_call(store: SessionStore) -> None:
    buf = {n: np.zeros(3) for n in store.streams["features"].names}
    with store.writer() as w:
        w.append_samples("features", [0.0, 0.04, 0.08], buf)
        for v in buf.values():
            v[:] = 99.0  # the loop refills its buffer at once
    _, cols = store.read_stream("features")
    np.testing.assert_array_equal(cols["rms_0"], np.zeros(3))


@pytest.mark.parametrize(
    ("stream", "t", "mutate", "message"),
    [
        ("nope", [0.0], None, "unknown stream 'nope'"),
        ("features", [0.0], lambda c: c.pop("rms_2"), r"missing columns \['rms_2'\]"),
        ("features", [0.0], lambda c: c.update(extra=1.0), r"unexpected \['extra'\]"),
        ("features", [0.0, 1.0], lambda c: c.update(rms_1=[1.0, 2.0, 3.0]), "column 'rms_1'"),
        ("features", [np.nan], None, "t_s must be finite"),
    ],
)
def test_bad_samples_are_rejected_at_the_call(store, stream, t, mutate, message) -> None:
    cols = {n: 0.0 for n in store.streams["features"].names}
    if mutate:
        mutate(cols)
    with store.writer() as w, pytest.raises(StorageSchemaError, match=message):
        w.append_samples(stream, t, cols)


def test_full_queue_drops_without_blocking_and_is_recorded(store: SessionStore) -> None:
    names = store.streams["features"].names
    w = store.writer(queue_batches=3, start=False)  # thread not running: the queue fills
    accepted = [w.append_samples("features", k * 0.04, {n: 1.0 for n in names}) for k in range(8)]
    assert accepted == [True] * 3 + [False] * 5
    assert (w.stats().dropped_batches, w.stats().dropped_rows) == (5, 5)
    w.start()
    w.close()
    assert store.stream_rows("features") == 3
    (ev,) = store.events(SAMPLES_DROPPED)
    assert ev.payload["batches_total"] == 5 and ev.payload["rows_total"] == 5
    assert ev.t_s == 2 * 0.04  # the latest committed sample time (the chunks' t1_s)


def test_durable_records_are_committed_when_the_future_resolves(store: SessionStore) -> None:
    w = store.writer()
    try:
        ev_id = w.append_event(
            "cue", 1.5, block_index=0, trial_index=2, payload={"x": [1, 2]}, wait=True
        ).result()
        # Read through a separate connection while the writer is still open.
        (ev,) = [e for e in store.events() if e.id == ev_id]
        assert (ev.kind, ev.t_s, ev.block_index, ev.trial_index, ev.payload) == (
            "cue",
            1.5,
            0,
            2,
            {"x": [1, 2]},
        )
    finally:
        w.close()
    kinds = [e.kind for e in store.events()]
    assert kinds[0] == WRITER_OPEN and kinds[-1] == WRITER_CLOSE


def test_end_trial_stores_row_and_event_and_counts_attempts(store: SessionStore) -> None:
    with store.writer() as w:
        w.start_trial(1, 4, 10.0)
        a0 = w.end_trial(
            Trial(1, 4, "timeout", 10.0, 14.0, "B", measures={"PE_rad": 0.1}), wait=True
        ).result()
        a1 = w.end_trial(Trial(1, 4, "success", 15.0, 17.0, "B"), wait=True).result()
    assert (a0, a1) == (0, 1)
    trials = store.trials()
    assert [(t.attempt, t.outcome, t.measures) for t in trials] == [
        (0, "timeout", {"PE_rad": 0.1}),
        (1, "success", {}),
    ]
    assert [e.kind for e in store.events()].count(TRIAL_END) == 2
    assert [e.kind for e in store.events()].count(TRIAL_START) == 1


def test_model_hash_is_sha256_of_canonical_parameters(store: SessionStore) -> None:
    params = {"l_opt_m": np.float64(0.05), "F_max_n": np.array([300.0, 250.0])}
    with store.writer() as w:
        digest = w.append_model(Model("M", params, bounds={"l_opt_m": [0.01, 0.1]})).result()
    # Canonical form as documented: sorted keys, no spaces, plain JSON numbers.
    text = json.dumps(
        {"F_max_n": [300.0, 250.0], "l_opt_m": 0.05}, sort_keys=True, separators=(",", ":")
    )
    assert digest == hashlib.sha256(text.encode()).hexdigest()
    (m,) = store.models()
    assert (m.sha256, m.parameters, m.bounds) == (
        digest,
        json.loads(text),
        {"l_opt_m": [0.01, 0.1]},
    )


def test_wrong_model_hash_and_kind_are_rejected(store: SessionStore) -> None:
    with store.writer() as w:
        with pytest.raises(StorageSchemaError, match="does not match"):
            w.append_model(Model("M", {"a": 1}, sha256="0" * 64))
        with pytest.raises(StorageSchemaError, match="'M' or 'B'"):
            w.append_model(Model("X", {"a": 1}))  # type: ignore[arg-type]
    assert store.models() == []


def test_duplicate_answer_is_rejected_and_nothing_of_it_stored(store: SessionStore) -> None:
    with store.writer() as w:
        assert w.append_answers([_answer("Q1"), _answer("Q2")]).result() == 2
        with pytest.raises(DuplicateAnswerError, match="'Q2' was already answered for block 0"):
            w.append_answers([_answer("Q3"), _answer("Q2", "poor")])
        w.append_answers([_answer("Q1", "poor", occasion=1)])  # a later showing is fine
        w.append_event("after", 1.0, wait=True)  # the writer keeps working
    stored = [(a.item_id, a.value, a.occasion) for a in store.answers()]
    assert stored == [("Q1", "good", 0), ("Q2", "good", 0), ("Q1", "poor", 1)]
    assert "after" in [e.kind for e in store.events()]


def test_records_that_cannot_be_json_are_rejected_at_the_call(store: SessionStore) -> None:
    with store.writer() as w:
        with pytest.raises(ValueError, match="event 'x' payload"):
            w.append_event("x", 0.0, payload={"bad": object()})
        with pytest.raises(ValueError, match="payload"):
            w.append_event("x", 0.0, payload={"nan": float("nan")})
        with pytest.raises(StorageSchemaError, match="trial outcome"):
            w.end_trial(Trial(0, 0, ""))


def test_closed_writer_refuses_more_work(store: SessionStore) -> None:
    w = store.writer()
    w.close()
    w.close()  # idempotent
    with pytest.raises(StorageWriterError, match="closed"):
        w.append_event("late", 0.0)
    with pytest.raises(StorageWriterError, match="closed"):
        w.append_samples("features", 0.0, {n: 0.0 for n in store.streams["features"].names})


def test_writer_failure_is_reported_to_waiting_callers(store: SessionStore) -> None:
    w = store.writer(start=False)
    store.db_path.unlink()  # the database vanished (disk removed, folder deleted)
    for suffix in ("-wal", "-shm"):
        store.db_path.with_name(store.db_path.name + suffix).unlink(missing_ok=True)
    store.folder.rmdir()
    fut = w.append_event("lost", 0.0)
    w.start()
    with pytest.raises(StorageWriterError, match="failed"):
        fut.result(timeout=10)
    assert w.failure is not None
    with pytest.raises(StorageWriterError, match="failed"):
        w.append_event("more", 0.0)


def test_one_statement_record_that_fails_is_undone_alone(store: SessionStore) -> None:
    # A Statement runs without a savepoint: SQLite itself must undo the failed INSERT
    # and keep the transaction, so the records around it in the same commit are stored.
    w = store.writer(start=False)  # queue all three first: one transaction holds them
    before = w.append_event("before", 1.0)
    bad_sql = insert_sql("blocks", ("block_index", "status"))
    bad = w._submit(Statement(bad_sql, (0, "bogus")))  # violates a NOT NULL and the CHECK
    after = w.append_event("after", 2.0)
    w.start()
    with pytest.raises(sqlite3.IntegrityError, match="constraint failed"):
        bad.result(timeout=10)
    assert before.result(timeout=10) < after.result(timeout=10)
    w.close()
    assert store.blocks() == []
    assert [e.kind for e in store.events()][1:3] == ["before", "after"]


def test_records_wake_off_lets_records_ride_the_next_commit(store: SessionStore) -> None:
    w = store.writer(start=False)  # the default: a record wakes the writer at once
    w.append_event("now", 0.0)
    assert w._engine.wake.is_set()
    w.close()
    lazy = store.writer(start=False, records_wake=False)  # thread stopped: the flag stays
    assert not lazy._engine.wake.is_set()  # not even writer_open woke it
    ev = lazy.append_event("later", 1.0)
    answers = lazy.append_answers([_answer("Q1")], wait=False)
    assert not lazy._engine.wake.is_set()
    lazy.start()
    lazy.flush()  # a flush wakes it: everything queued before is committed
    assert ev.done() and answers.result(timeout=0) == 1
    lazy.close()
    assert [e.kind for e in store.events()].count("later") == 1


def _old_chunks(parts: list[tuple[np.ndarray, np.ndarray]], max_rows: int) -> list[tuple]:
    """The committer's chunks before the per-stream column buffer (the reference): the
    blocks concatenated, cut every ``max_rows`` rows, each chunk's columns by ``.T``."""
    t = np.concatenate([p[0] for p in parts])
    v = np.concatenate([p[1] for p in parts], axis=0)
    return [
        (t[i : i + max_rows], v[i : i + max_rows].T.astype("<f8").tobytes())
        for i in range(0, t.shape[0], max_rows)
    ]


@pytest.mark.parametrize("max_rows", [1, 4, 7, 18, 1000])
def test_chunks_from_the_column_buffer_equal_the_concatenated_ones(
    store: SessionStore, max_rows: int
) -> None:
    c = Committer(
        store.db_path, list(store.streams), queue.SimpleQueue(), queue.SimpleQueue(),
        interval_s=1.0, max_rows=max_rows, wall_clock=lambda: "2026-03-01T09:00:00+00:00",
    )  # fmt: skip
    rng = np.random.default_rng(3)
    width = len(store.streams["state"].names)
    for rounds in range(2):  # the buffer is reused, and grown, between commits
        sizes = [3, 5, 9, 1, 1, 6] if rounds == 0 else [17, 2]
        parts, t0 = [], 0
        for n in sizes:
            parts.append((np.arange(t0, t0 + n) / 1000.0, rng.standard_normal((n, width))))
            t0 += n
        c._pending["state"].extend(parts)
        got = [(t.copy(), bytes(memoryview(v).cast("B"))) for _, t, v in c._chunks()]
        want = _old_chunks(parts, max_rows)
        assert len(got) == len(want)
        for (t_g, b_g), (t_w, b_w) in zip(got, want, strict=True):
            assert t_g.tobytes() == t_w.tobytes() and b_g == b_w
        assert c._pending["state"] == []
