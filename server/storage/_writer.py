"""SessionWriter: batched, append-only writes off the real-time loop.

The loop calls ``append_samples`` (copies the arrays, one non-blocking queue put)
or ``append_rows`` (several streams' row blocks in one put, taken over without a
copy: the runtime's hand-off, once per flush period) and the durable calls
(``append_event``, ``end_trial``, ``append_answers`` ...), which serialise their
record on the caller's thread and return a Future. A background thread owns the
only write connection and every ``commit_interval_s`` (default 50 ms) commits the
queued samples as one chunk per stream with ``synchronous=NORMAL``. When durable
records are queued it commits at once: pending samples first, then the records,
in one transaction with ``synchronous=FULL``; their futures resolve only after
that commit.

So a SIGKILL loses only what was still queued or pending: at most about one
commit interval of samples (plus the writer's lag) and no record whose future
has resolved. If the sample queue is full the batch is dropped (the loop never
blocks), counted, and a ``samples_dropped`` event is written with the counts.
"""

from __future__ import annotations

import math
import queue
import threading
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from server.storage import _sql_write as w
from server.storage._committer import Committer, Durable, SampleBatch, SampleGroup
from server.storage._errors import StorageSchemaError, StorageWriterError
from server.storage._records import (
    TRIAL_START,
    WRITER_CLOSE,
    WRITER_OPEN,
    Answer,
    BlockProgress,
    ConnectionEvent,
    Event,
    Model,
    SourceSettings,
    Trial,
)
from server.storage._sqlite import software_versions, utc_now
from server.storage._write_settings import WriteSettings, write_settings

if TYPE_CHECKING:
    from server.storage._store import SessionStore


@dataclass(frozen=True, slots=True)
class WriterStats:
    """Counters since the writer started."""

    queued_batches: int
    dropped_batches: int
    dropped_rows: int
    committed_rows: dict[str, int]
    commits: int
    max_commit_s: float  # longest commit [s] (a kill during it loses that much more)
    failed: bool
    cpu_s: float = 0.0  # CPU time of the writer thread so far [s]
    # the part of cpu_s inside commits [s]: "chunks" (BEGIN and the chunk INSERTs),
    # "records", "commit" (COMMIT: WAL frames, fsync, automatic checkpoints)
    cpu_parts: dict[str, float] = field(default_factory=dict)


_F64 = np.dtype(np.float64)  # a dtype compares faster with a dtype than with the type


def all_finite(x: np.ndarray) -> bool:
    """True if every element of the float64 vector ``x`` is finite.

    A NaN or an infinity makes the sum of squares non-finite, so a finite ``x @ x``
    proves ``x`` finite in one call (~0.5 us against ~2.5 us for ``isfinite().all()``,
    which the loop's hand-off paid per stream); only a non-finite one (a bad value, or
    an overflow past 1e154, which numpy warns of) needs the element-wise check that
    decides.
    """
    return math.isfinite(x.dot(x)) or bool(np.isfinite(x).all())


class SessionWriter:
    """Background writer of one session (see module docstring).

    ``queue_batches`` bounds the sample queue (in calls, not rows);
    ``max_chunk_rows`` caps the rows of one stored chunk; ``wait_timeout_s``
    bounds every ``wait=True`` call. ``start=False`` leaves the thread stopped
    until :meth:`start` (tests use it to fill the queue deterministically).

    ``records_wake=False`` is for headless (in-silico) runs only: a durable record
    queued with ``wait=False`` then does not wake the writer but rides the next
    commit (at most ``commit_interval_s`` later, or the next waking call), so a fast
    run commits per interval, not per burst of events; its future resolves then.
    ``wait=True`` calls, ``flush`` and ``close`` still wake it. The live server keeps
    the default (every record committed at once).

    ``mode`` is ``"live"`` (the default: DESIGN §4's durability) or ``"insilico"``
    (a rollback journal, no fsync, a commit every 200 ms: for sessions that can be
    simulated again; see ``_write_settings``), or a ``WriteSettings``; an explicit
    ``commit_interval_s`` overrides the mode's. The stored rows are the same.
    """

    def __init__(
        self,
        store: SessionStore,
        *,
        queue_batches: int = 8192,
        commit_interval_s: float | None = None,
        max_chunk_rows: int = 4096,
        wait_timeout_s: float = 30.0,
        wall_clock: Callable[[], str] = utc_now,
        start: bool = True,
        records_wake: bool = True,
        mode: str | WriteSettings = "live",
    ) -> None:
        settings = write_settings(mode)
        if commit_interval_s is None:  # the mode's: 50 ms live
            commit_interval_s = settings.commit_interval_s
        if queue_batches < 1 or max_chunk_rows < 1 or not commit_interval_s > 0:
            raise ValueError("queue_batches, max_chunk_rows and commit_interval_s must be > 0")
        self._schemas = dict(store.streams)
        self._names = {k: s.names for k, s in self._schemas.items()}
        self._name_sets = {k: frozenset(n) for k, n in self._names.items()}
        self._widths = {k: len(n) for k, n in self._names.items()}
        # A SimpleQueue bounded here, not a Queue(maxsize): its put takes no Python-level
        # lock or condition (a Queue put cost the loop ~8 us). With one producer (the
        # loop) the bound is exact; another producer can pass it by its own puts at most.
        self._queue_batches = queue_batches
        self._samples: queue.SimpleQueue[SampleGroup] = queue.SimpleQueue()
        self._durable: queue.SimpleQueue[Durable] = queue.SimpleQueue()
        self._wait_timeout_s = wait_timeout_s
        self._wall = wall_clock
        self._records_wake = records_wake
        self._lock = threading.Lock()  # closing vs queueing a durable record
        self._engine = Committer(
            store.db_path,
            list(self._schemas),
            self._samples,
            self._durable,
            interval_s=commit_interval_s,
            max_rows=max_chunk_rows,
            wall_clock=wall_clock,
            settings=settings,
        )
        self._thread = threading.Thread(target=self._engine.run, name="session-writer", daemon=True)
        self._submit(
            w.prepare_event(Event(WRITER_OPEN, None, payload=software_versions()), self._wall())
        )
        if start:
            self.start()

    # ----- loop side -----------------------------------------------------------------------

    def start(self) -> None:
        self._thread.start()

    def append_samples(
        self, stream: str, t_s: float | np.ndarray, columns: Mapping[str, Any]
    ) -> bool:
        """Queue rows of ``stream``: ``t_s`` (n,) [s] and ``{column: (n,) or scalar}``.

        Copies the data, never blocks. Returns False if the queue was full and
        the batch was dropped (counted and recorded as a ``samples_dropped`` event).
        """
        self._check_open()
        names = self._names.get(stream)
        if names is None:
            raise StorageSchemaError(f"unknown stream {stream!r}; declared: {list(self._schemas)}")
        t = np.array(t_s, dtype=np.float64, ndmin=1)
        if t.ndim != 1 or not all_finite(t):
            raise StorageSchemaError(f"stream {stream!r}: t_s must be finite, shape (n,)")
        if columns.keys() != self._name_sets[stream]:
            got = set(columns)
            raise StorageSchemaError(
                f"stream {stream!r}: missing columns {sorted(self._name_sets[stream] - got)},"
                f" unexpected {sorted(got - self._name_sets[stream])}"
            )
        values = np.empty((t.shape[0], len(names)))
        for i, name in enumerate(names):
            try:
                values[:, i] = columns[name]
            except (ValueError, TypeError):
                raise StorageSchemaError(
                    f"stream {stream!r} column {name!r}: expected {t.shape[0]} numbers"
                    f" (or one scalar), got shape {np.shape(columns[name])}"
                ) from None
        return self._put(((stream, t, values),), t.shape[0])

    def append_rows(self, batches: Sequence[SampleBatch]) -> bool:
        """Queue row blocks of one or more streams as one item: ``(stream, t_s, rows)``
        each, ``t_s`` (n,) float64 [s] and ``rows`` (n, columns) float64 with the
        columns in the schema's order (``StreamSchema.names``).

        The arrays are taken over, not copied: the caller must not change them after
        the call (the runtime hands fresh copies). Checks every batch before queueing
        any (a StorageSchemaError names the stream and what is wrong); never blocks.
        Returns False if the queue was full and the whole call was dropped (each batch
        counted, as ``append_samples`` counts its one).
        """
        self._check_open()
        rows_total = 0
        for stream, t, rows in batches:
            width = self._widths.get(stream)
            if width is None:
                raise StorageSchemaError(
                    f"unknown stream {stream!r}; declared: {list(self._schemas)}"
                )
            if not isinstance(t, np.ndarray) or t.dtype != _F64 or t.ndim != 1:
                raise StorageSchemaError(f"stream {stream!r}: t_s must be float64, shape (n,)")
            if not all_finite(t):
                raise StorageSchemaError(f"stream {stream!r}: t_s must be finite, shape (n,)")
            n = t.shape[0]
            shape_ok = isinstance(rows, np.ndarray) and rows.shape == (n, width)
            if not shape_ok or rows.dtype != _F64:
                raise StorageSchemaError(
                    f"stream {stream!r}: rows must be float64 of shape ({n}, {width}),"
                    f" got {getattr(rows, 'dtype', type(rows).__name__)} {np.shape(rows)}"
                )
            rows_total += n
        return self._put(tuple(batches), rows_total)

    def _put(self, group: SampleGroup, rows: int) -> bool:
        if self._samples.qsize() >= self._queue_batches:
            self._engine.count_drop(rows, len(group))
            return False
        self._samples.put(group)
        return True

    # ----- durable records -----------------------------------------------------------------

    def append_event(
        self,
        kind: str,
        t_s: float | None,
        *,
        block_index: int | None = None,
        trial_index: int | None = None,
        payload: Any = None,
        wait: bool = False,
    ) -> Future[int]:
        """Queue an event; the future resolves to its id once committed durably."""
        ev = Event(kind, t_s, block_index, trial_index, payload)
        return self._submit(w.prepare_event(ev, self._wall()), wait)

    def start_trial(
        self,
        block_index: int,
        trial_index: int,
        t_s: float,
        *,
        payload: Any = None,
        wait: bool = False,
    ) -> Future[int]:
        """``trial_start`` event; put method/condition/target_rad in ``payload`` for recover()."""
        return self.append_event(
            TRIAL_START,
            t_s,
            block_index=block_index,
            trial_index=trial_index,
            payload=payload,
            wait=wait,
        )

    def end_trial(self, trial: Trial, *, wait: bool = False) -> Future[int]:
        """The trial's row and its ``trial_end`` event; resolves to the attempt number."""
        return self._submit(w.prepare_trial_end(trial, self._wall()), wait)

    def block_progress(self, progress: BlockProgress, *, wait: bool = False) -> Future[int]:
        return self._submit(w.prepare_block(progress, self._wall()), wait)

    def append_model(self, model: Model, *, wait: bool = True) -> Future[str]:
        """Store a trained model; resolves to the SHA-256 of its parameters."""
        op, digest = w.prepare_model(model, self._wall())
        return self._submit(lambda conn: (op(conn), digest)[1], wait)

    def append_answers(self, answers: Sequence[Answer], *, wait: bool = True) -> Future[int]:
        """Store one form submission atomically; DuplicateAnswerError if any item was stored."""
        return self._submit(w.prepare_answers(answers), wait)

    def set_protocol(self, protocol: Mapping[str, Any], *, wait: bool = False) -> Future[str]:
        op, digest = w.prepare_protocol(protocol, self._wall())
        return self._submit(lambda conn: (op(conn), digest)[1], wait)

    def set_source(self, settings: SourceSettings, *, wait: bool = False) -> Future[int]:
        return self._submit(w.prepare_source(settings, self._wall()), wait)

    def connection_event(self, ev: ConnectionEvent, *, wait: bool = False) -> Future[int]:
        return self._submit(w.prepare_connection(ev, self._wall()), wait)

    def flush(self, timeout_s: float | None = None) -> None:
        """Block until everything queued so far is committed with synchronous=FULL."""
        fut = self._submit(None, wait=False)
        fut.result(timeout=self._wait_timeout_s if timeout_s is None else timeout_s)

    def close(self, timeout_s: float | None = None) -> None:
        """Commit everything queued, write ``writer_close``, stop the thread. Idempotent."""
        with self._lock:
            if self._engine.closing:
                return
            self._queue(w.prepare_event(Event(WRITER_CLOSE, None), self._wall()))
            self._engine.closing = True
        self._engine.wake.set()
        if self._thread.ident is None:  # never started: run it now to commit the queue
            self._thread.start()
        self._thread.join(self._wait_timeout_s if timeout_s is None else timeout_s)

    def __enter__(self) -> SessionWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def stats(self) -> WriterStats:
        e = self._engine
        batches, rows = e.dropped()
        failed = e.failure is not None
        return WriterStats(
            self.backlog,
            batches,
            rows,
            dict(e.committed),
            e.commits,
            e.max_commit_s,
            failed,
            e.cpu_s,
            dict(e.cpu_parts),
        )

    @property
    def records_wake(self) -> bool:
        """True when every durable record wakes the writer (the live default)."""
        return self._records_wake

    @property
    def settings(self) -> WriteSettings:
        """The SQLite settings the writer's connection commits with."""
        return self._engine.settings

    @property
    def commit_interval_s(self) -> float:
        """Seconds between the writer's sample commits."""
        return self._engine.interval_s

    @property
    def applied(self) -> dict[str, str]:
        """The writer connection's settings as SQLite reported them once the thread had
        opened it (empty before)."""
        return dict(self._engine.applied)

    @property
    def backlog(self) -> int:
        """Sample batches queued and not yet taken by the writer thread."""
        return self._samples.qsize()

    @property
    def failure(self) -> BaseException | None:
        """The exception that stopped the writer thread, if any."""
        return self._engine.failure

    # ----- internals -----------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._engine.failure is not None:
            raise StorageWriterError(f"session writer failed: {self._engine.failure}")
        if self._engine.closing:
            raise StorageWriterError("session writer is closed")

    def _queue(self, op: w.Op | None) -> Future[Any]:
        fut: Future[Any] = Future()
        self._durable.put(Durable(op, fut))
        return fut

    def _submit(self, op: w.Op | None, wait: bool = False) -> Future[Any]:
        with self._lock:
            self._check_open()
            fut = self._queue(op)
        if wait or op is None or self._records_wake:
            self._engine.wake.set()
        if wait:
            fut.result(timeout=self._wait_timeout_s)
        return fut
