"""The writer thread behind SessionWriter: drains the queues, commits, resolves futures.

Each cycle (``interval_s``, or at once when a durable record arrives) it takes
every queued sample batch and durable record, then runs one transaction: the
samples as chunks of at most ``max_rows`` rows per stream, a ``samples_dropped``
event if batches were dropped since the last one, then each record in its own
savepoint (a rejected record, e.g. a duplicate answer, is undone alone). The
transaction commits with ``synchronous=FULL`` if it holds records, else NORMAL
(the PRAGMA runs only when the mode changes; an in-silico writer's ``WriteSettings``
give other modes, see ``_write_settings``). A record of one statement needs no
savepoint: SQLite undoes a failed statement alone.
Futures resolve after the commit. Any other error (disk full, I/O) stops the
thread and fails every waiting future.
"""

from __future__ import annotations

import itertools
import queue
import sqlite3
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from server.storage import _sql_write as w
from server.storage._errors import StorageWriterError
from server.storage._records import SAMPLES_DROPPED, Event
from server.storage._sqlite import connect
from server.storage._write_settings import LIVE_WRITES, WriteSettings, read_back

SampleBatch = tuple[str, np.ndarray, np.ndarray]  # stream, t_s (n,), rows (n, columns)
SampleGroup = tuple[SampleBatch, ...]  # one item of the sample queue (one producer call)


@dataclass(slots=True)
class Durable:
    """A durable record's write (None: a barrier for flush) and its caller's future."""

    op: w.Op | None
    future: Future[Any]


class Committer:
    """Owns the only write connection of a session; run on its own thread."""

    def __init__(
        self,
        db_path: Path,
        streams: list[str],
        samples: queue.SimpleQueue[SampleGroup],
        durable: queue.SimpleQueue[Durable],
        *,
        interval_s: float,
        max_rows: int,
        wall_clock: Callable[[], str],
        settings: WriteSettings = LIVE_WRITES,
    ) -> None:
        self._db_path = db_path
        self.settings = settings
        self._samples = samples
        self._durable = durable
        self.interval_s = interval_s
        self._max_rows = max_rows
        self._wall = wall_clock
        self.wake = threading.Event()
        self.closing = False  # set by the front end once its last record is queued
        self.failure: BaseException | None = None
        self.commits = 0
        self.max_commit_s = 0.0  # longest transaction incl. any WAL checkpoint it triggered
        # CPU time of the writer thread [s] (thread_time: a profile of the loop's thread
        # does not see it, yet it shares the process's cores with the loop)
        self.cpu_s = 0.0
        self.committed = dict.fromkeys(streams, 0)
        # the writer thread's CPU by part of a commit [s]: the chunk INSERTs, the records,
        # and COMMIT itself (WAL frames, fsync and any automatic checkpoint it runs)
        self.cpu_parts = {"chunks": 0.0, "records": 0.0, "commit": 0.0}
        self._pending: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {s: [] for s in streams}
        self._scratch: dict[str, np.ndarray] = {}  # per stream: a chunk's columns (_chunks)
        self._drop_lock = threading.Lock()
        self._dropped = [0, 0]  # batches, rows
        self._dropped_recorded = 0
        self._last_t: float | None = None
        # the connection's synchronous mode: switched only when a commit needs the other
        # one (a run of durable commits pays no PRAGMA pair each); apply() sets samples'
        self._sync = settings.sync_samples
        # the connection's settings as SQLite reported them after apply() (tests)
        self.applied: dict[str, str] = {}

    def count_drop(self, rows: int, batches: int = 1) -> None:
        """Called by the producer when the sample queue was full."""
        with self._drop_lock:
            self._dropped[0] += batches
            self._dropped[1] += rows

    def dropped(self) -> tuple[int, int]:
        """(batches, rows) dropped so far."""
        with self._drop_lock:
            return self._dropped[0], self._dropped[1]

    def run(self) -> None:
        cpu0 = time.thread_time()
        try:
            conn = connect(self._db_path)
            self.settings.apply(conn)
            self.applied = read_back(conn)
        except BaseException as exc:
            self._fail(exc, [])
            return
        next_commit = time.monotonic() + self.interval_s
        try:
            while True:
                self.cpu_s = time.thread_time() - cpu0
                delay = next_commit - time.monotonic()
                if delay > 0:
                    self.wake.wait(delay)
                self.wake.clear()
                durable = _drain(self._durable)
                for group in _drain(self._samples):
                    for stream, t, v in group:
                        self._pending[stream].append((t, v))
                stop = self.closing and self._durable.empty()
                now = time.monotonic()
                if durable or stop or now >= next_commit:
                    if not self._commit(conn, durable):
                        return
                    next_commit = now + self.interval_s
                if stop and self._samples.empty() and self._durable.empty():
                    return
        finally:
            try:
                if self.failure is None:
                    self.settings.restore(conn)
            finally:
                conn.close()
            self.cpu_s = time.thread_time() - cpu0

    def _chunks(self) -> Iterator[SampleBatch]:
        """Each stream's pending rows as chunks of at most ``max_rows``: ``(stream,
        t_s (n,), columns (columns, n))``, rows in arrival order.

        ``columns`` is C-contiguous little-endian float64, column by column: the chunk
        blob's own layout, filled straight from the row blocks into a buffer kept per
        stream (valid until the next chunk: SQLite copies a blob when it binds it). One
        copy of the rows, no allocation; concatenating the blocks and then copying the
        transposed rows into bytes made two copies and two fresh arrays of the chunk's
        size (``bench handoff``: the chunks' part of the writer thread)."""
        for stream, parts in self._pending.items():
            if not parts:
                continue
            t = parts[0][0] if len(parts) == 1 else np.concatenate([p[0] for p in parts])
            width = parts[0][1].shape[1]
            n_total = t.shape[0]
            size = width * min(n_total, self._max_rows)
            scratch = self._scratch.get(stream)
            if scratch is None or scratch.shape[0] < size:
                scratch = self._scratch[stream] = np.empty(size, dtype="<f8")
            k, i = 0, 0  # the part being copied and the next row of it
            for a in range(0, n_total, self._max_rows):
                m = min(self._max_rows, n_total - a)
                out = scratch[: width * m].reshape(width, m)
                j = 0
                while j < m:
                    rows = parts[k][1]
                    take = min(m - j, rows.shape[0] - i)
                    out[:, j : j + take] = rows[i : i + take].T
                    j += take
                    i += take
                    if i == rows.shape[0]:
                        k, i = k + 1, 0
                yield stream, t[a : a + m], out
            parts.clear()

    def _dropped_op(self) -> w.Op | None:
        batches, rows = self.dropped()
        if batches == self._dropped_recorded:
            return None
        payload = {
            "batches_total": batches,
            "rows_total": rows,
            "batches_new": batches - self._dropped_recorded,
        }
        self._dropped_recorded = batches
        return w.prepare_event(Event(SAMPLES_DROPPED, self._last_t, payload=payload), self._wall())

    def _commit(self, conn: sqlite3.Connection, durable: list[Durable]) -> bool:
        results: list[tuple[Durable, Any, BaseException | None]] = []
        counts = dict.fromkeys(self.committed, 0)
        started = time.monotonic()
        try:
            if (sync := self.settings.sync_of(bool(durable))) != self._sync:
                conn.execute(f"PRAGMA synchronous={sync}")
                self._sync = sync
            c0 = time.thread_time()
            conn.execute("BEGIN IMMEDIATE")
            for stream, t, v in self._chunks():
                t_max = w.insert_chunk(conn, stream, t, v)
                counts[stream] += t.shape[0]
                self._last_t = t_max if self._last_t is None else max(self._last_t, t_max)
            c1 = time.thread_time()
            if (op := self._dropped_op()) is not None:
                op(conn)
            results = [_apply(conn, item) for item in durable]
            c2 = time.thread_time()
            conn.execute("COMMIT")
            parts = self.cpu_parts
            parts["chunks"] += c1 - c0
            parts["records"] += c2 - c1
            parts["commit"] += time.thread_time() - c2
        except BaseException as exc:  # disk full, I/O error: stop and report
            if conn.in_transaction:
                conn.execute("ROLLBACK")
            self._fail(exc, durable)
            return False
        self.commits += 1
        self.max_commit_s = max(self.max_commit_s, time.monotonic() - started)
        for k, n in counts.items():
            self.committed[k] += n
        for item, value, exc in results:
            if exc is None:
                item.future.set_result(value)
            else:
                item.future.set_exception(exc)
        return True

    def _fail(self, exc: BaseException, durable: list[Durable]) -> None:
        self.failure = exc
        err = StorageWriterError(f"session writer failed, records not stored: {exc}")
        for item in itertools.chain(durable, _drain(self._durable)):
            item.future.set_exception(err)


def _apply(conn: sqlite3.Connection, item: Durable) -> tuple[Durable, Any, BaseException | None]:
    if item.op is None:
        return item, None, None
    if type(item.op) is w.Statement:  # one statement: a failure undoes itself
        try:
            return item, item.op(conn), None
        except (ValueError, sqlite3.IntegrityError) as exc:
            return item, None, exc
    conn.execute("SAVEPOINT item")
    try:
        value = item.op(conn)
    except (ValueError, sqlite3.IntegrityError) as exc:
        conn.execute("ROLLBACK TO item")
        conn.execute("RELEASE item")
        return item, None, exc
    conn.execute("RELEASE item")
    return item, value, None


def _drain(q: queue.Queue | queue.SimpleQueue) -> list:
    out = []
    while True:
        try:
            out.append(q.get_nowait())
        except queue.Empty:
            return out
