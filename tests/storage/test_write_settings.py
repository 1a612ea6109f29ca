"""The writer's SQLite settings: an in-silico session stores what a live one stores.

The live settings (DESIGN §4) and the in-silico ones write the same session here, with
a fixed wall clock; every stored row must be equal. The in-silico settings switch the
journal to ``TRUNCATE`` and back to WAL at close; WAL without fsync (a candidate
``bench handoff`` compares) is written too.
"""

from __future__ import annotations

import queue
import sqlite3
import subprocess
import sys
from concurrent.futures import Future
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from server.storage import (
    INSILICO_WRITES,
    LIVE_WRITES,
    Answer,
    BlockProgress,
    DataRoot,
    DuplicateAnswerError,
    Model,
    SessionStore,
    Trial,
    WriteSettings,
    write_settings,
)
from server.storage._committer import Committer, Durable
from server.storage._sqlite import connect
from server.storage._write_settings import read_back

from .conftest import state_rows

WALL = "2026-03-01T09:00:00+00:00"
WAL_OFF = WriteSettings("wal-off", "OFF", "OFF")


def _write(root: DataRoot, sid: str, mode: str | WriteSettings) -> SessionStore:
    """The same session through a writer of ``mode``: samples in several hand-offs (the
    runtime's row blocks and per-column calls), events, trials, blocks, a model, answers
    with a rejected duplicate (a savepoint rolled back) and a flush between."""
    store = root.create_session(sid, "P01")
    names = store.streams["state"].names
    with store.writer(wall_clock=lambda: WALL, mode=mode, records_wake=False) as w:
        w.block_progress(BlockProgress(0, "started", 0.0, name="reach"))
        for k in range(6):
            t = np.arange(k * 300, (k + 1) * 300) / 1000.0
            cols = state_rows(store, t, seed=k)
            rows = np.column_stack([cols[n] for n in names])
            assert w.append_rows([("state", t, rows)])
            t_emg = np.arange(k * 60, (k + 1) * 60) / 200.0
            emg = {n: np.sin(t_emg * (i + 1)) for i, n in enumerate(store.streams["emg"].names)}
            assert w.append_samples("emg", t_emg, emg)
            w.start_trial(0, k, k * 0.3, payload={"method": "M", "target_rad": 0.1 * k})
            w.end_trial(Trial(0, k, "success", k * 0.3, k * 0.3 + 0.25, "M", measures={"k": k}))
            if k == 2:
                w.flush()
        w.append_model(Model("M", {"w": [1.0, 2.0]}, name="m", t_s=1.0))
        item = Answer("post", 0, "Q1", "good", 0, WALL, WALL, 0)
        w.append_answers([item])
        with pytest.raises(DuplicateAnswerError):
            w.append_answers([item, Answer("post", 0, "Q2", "ok", 1, WALL, WALL, 0)])
        w.block_progress(BlockProgress(0, "completed", 1.8, name="reach"))
    return store


def _content(store: SessionStore) -> tuple[Any, ...]:
    streams = {}
    for name in store.streams:
        t_s, cols = store.read_stream(name)
        streams[name] = (t_s.tobytes(), {k: v.tobytes() for k, v in sorted(cols.items())})
    events = [(e.kind, e.t_s, e.block_index, e.trial_index, e.payload) for e in store.events()]
    # writer_open's payload holds the software versions: the same in one process
    return (
        streams,
        events,
        store.trials(),
        store.blocks(),
        store.models(),
        store.answers(),
        store.meta() | {"session_id": None, "created_utc": None},
    )


@pytest.mark.parametrize("mode", [INSILICO_WRITES, WAL_OFF], ids=lambda m: m.name)
def test_the_same_session_is_stored_whatever_the_settings(
    root: DataRoot, mode: WriteSettings
) -> None:
    live = _content(_write(root, "live", "live"))
    other_store = _write(root, "other", mode)
    assert _content(other_store) == live
    assert other_store.integrity_check() == "ok"
    assert len(live[0]["state"][0]) == 1800 * 8  # every row was there to compare


def test_each_writer_runs_with_its_settings_and_leaves_a_wal_file(root: DataRoot) -> None:
    seen = {}
    for mode in (LIVE_WRITES, INSILICO_WRITES, WAL_OFF):
        store = root.create_session(f"s_{mode.name}", "P01")
        w = store.writer(mode=mode)
        w.flush()  # the thread has opened its connection
        seen[mode.name] = w.applied
        assert w.settings is mode
        w.close()
        conn = sqlite3.connect(store.db_path)
        try:  # the file's journal mode is persistent for WAL only: WAL again after close
            assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal", mode.name
        finally:
            conn.close()
    # SQLite's codes: synchronous 0 = OFF, 1 = NORMAL; cache_size < 0 is in KiB
    assert seen["live"] == {
        "journal_mode": "wal", "synchronous": "1", "wal_autocheckpoint": "1000",
        "cache_size": "-2000",
    }  # fmt: skip
    assert seen["insilico"]["journal_mode"] == "truncate"
    assert seen["insilico"]["synchronous"] == "0"
    assert seen["wal-off"] == seen["live"] | {"synchronous": "0"}


def test_the_commit_interval_is_the_modes_unless_given(store: SessionStore) -> None:
    for mode, want in (("live", 0.05), ("insilico", 0.2)):
        w = store.writer(mode=mode, start=False)
        assert w.commit_interval_s == want
        w.close()
    w = store.writer(mode="insilico", commit_interval_s=0.01, start=False)
    assert w.commit_interval_s == 0.01
    w.close()


def _sync_seen(store: SessionStore, settings: WriteSettings) -> list[int]:
    """``PRAGMA synchronous`` inside five commits (records, records, samples, samples,
    records) of a Committer with ``settings`` (its connection set up as the thread's)."""
    c = Committer(
        store.db_path, list(store.streams), queue.SimpleQueue(), queue.SimpleQueue(),
        interval_s=1.0, max_rows=16, wall_clock=lambda: WALL, settings=settings,
    )  # fmt: skip
    conn = connect(store.db_path)
    settings.apply(conn)
    try:
        seen = []
        for durable in (True, True, False, False, True):
            items = []
            if durable:
                op = lambda k: k.execute("PRAGMA synchronous").fetchone()[0]  # noqa: E731
                items = [Durable(op, Future())]
            assert c._commit(conn, items)
            if durable:
                seen.append(items[0].future.result(timeout=0))
            else:
                seen.append(conn.execute("PRAGMA synchronous").fetchone()[0])
    finally:
        conn.close()
    return seen


def test_commits_of_records_are_full_only_in_the_live_settings(store: SessionStore) -> None:
    assert _sync_seen(store, LIVE_WRITES) == [2, 2, 1, 1, 2]  # FULL, FULL, NORMAL, NORMAL
    assert _sync_seen(store, INSILICO_WRITES) == [0, 0, 0, 0, 0]  # OFF throughout


def test_a_journal_that_cannot_be_switched_stays_wal(tmp_path: Path) -> None:
    # Another connection reading the file keeps it in WAL: the writer goes on in WAL
    # (the live journal) and says so, rather than fail the session.
    root = DataRoot(tmp_path / "sessions")
    root.add_participant("P01")
    store = root.create_session("s", "P01")
    reader = connect(store.db_path)
    reader.execute("BEGIN")
    reader.execute("SELECT * FROM meta").fetchall()
    try:
        conn = connect(store.db_path)
        conn.execute("PRAGMA busy_timeout=0")  # the writer's own waits up to 10 s
        INSILICO_WRITES.apply(conn)
        got = read_back(conn)
        conn.close()
    finally:
        reader.execute("COMMIT")
        reader.close()
    assert got["journal_mode"] == "wal"
    assert got["synchronous"] == "0"


def test_settings_are_checked_and_modes_named() -> None:
    assert write_settings("live") is LIVE_WRITES
    assert write_settings("insilico") is INSILICO_WRITES
    assert write_settings(WAL_OFF) is WAL_OFF
    with pytest.raises(ValueError, match="insilico"):
        write_settings("fast")
    with pytest.raises(ValueError, match="journal_mode"):
        WriteSettings("x", journal_mode="OFF")  # ROLLBACK TO would be undefined
    with pytest.raises(ValueError, match="sync_records"):
        WriteSettings("x", sync_records="EXTRA")
    # the live settings are DESIGN §4's: a change here changes the live server
    assert (LIVE_WRITES.sync_samples, LIVE_WRITES.sync_records) == ("NORMAL", "FULL")
    assert LIVE_WRITES.journal_mode == "WAL"
    assert LIVE_WRITES.wal_autocheckpoint_pages == 1000
    assert LIVE_WRITES.commit_interval_s == 0.05


def test_a_session_killed_mid_commit_in_a_rollback_journal_opens(tmp_path: Path) -> None:
    # A writer killed inside a transaction that wrote pages to the file leaves a hot
    # journal: made here by a child process that exits without committing. Opening the
    # session rolls it back (a read-only connection alone would refuse the file).
    root = DataRoot(tmp_path / "sessions")
    root.add_participant("P01")
    store = root.create_session("s", "P01")
    child = f"""
import os, sqlite3
c = sqlite3.connect({str(store.db_path)!r}, isolation_level=None)
c.execute("PRAGMA journal_mode=TRUNCATE"); c.execute("PRAGMA cache_size=10")
c.execute("BEGIN IMMEDIATE")
c.execute("UPDATE meta SET value_json = '0'")
for i in range(200):
    c.execute("INSERT INTO events (wall_utc, kind) VALUES ('w', ?)", ("k" * 4000,))
os._exit(0)
"""
    subprocess.run([sys.executable, "-c", child], check=True)
    journal = store.db_path.with_name(store.db_path.name + "-journal")
    assert journal.stat().st_size > 0  # hot: the test's premise
    again = SessionStore.open(store.folder)
    assert again.session_id == "s" and again.events() == []
    assert again.integrity_check() == "ok"
