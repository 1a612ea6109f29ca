"""SessionStore: one session folder ``<root>/<id>/`` holding ``session.sqlite`` (WAL).

Creation writes the schema, the declared streams and the metadata in one
durable transaction. Reads open a short-lived connection of their own, so they
are safe from any thread while a :class:`SessionWriter` writes (WAL readers
never block the writer). All writes after creation go through the writer.
"""

from __future__ import annotations

import contextlib
import os
import sqlite3
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from server.storage import _read, _recover
from server.storage._errors import (
    SessionExistsError,
    SessionNotFoundError,
    StorageSchemaError,
)
from server.storage._jsonutil import dumps, loads
from server.storage._paths import validate_participant_code, validate_session_id
from server.storage._records import (
    Answer,
    BlockProgress,
    ConnectionEvent,
    Event,
    Model,
    ResumePoint,
    SessionInfo,
    SourceSettings,
    Trial,
)
from server.storage._schema import StreamSchema, default_streams
from server.storage._sqlite import (
    add_indexes,
    connect,
    create_tables,
    integrity_check,
    missing_stream_indexes,
    software_versions,
    utc_now,
)
from server.storage._tables import SCHEMA_VERSION, TABLE_BY_NAME
from server.storage._writer import SessionWriter

DB_NAME = "session.sqlite"


def _roll_back_hot_journal(db: Path) -> None:
    """An in-silico writer (rollback journal, see ``_write_settings``) killed mid-commit
    leaves a non-empty ``-journal``; a read-only connection cannot roll it back and
    refuses the file, so a writable one does it first (SQLite rolls a hot journal back
    on its first read; a journal of a writer still at work is not hot and is left)."""
    journal = db.with_name(db.name + "-journal")
    try:
        if journal.stat().st_size == 0:
            return
    except FileNotFoundError:
        return
    # not connect(): it would switch the file to WAL under a writer still at work
    conn = sqlite3.connect(db, isolation_level=None, timeout=10.0)
    try:
        conn.execute("SELECT count(*) FROM sqlite_master").fetchone()
    except sqlite3.Error:
        pass  # a read-only folder: the read-only open below says what is wrong
    finally:
        conn.close()


class SessionStore:
    """A session's database. Use :meth:`create` or :meth:`open`, not the constructor."""

    def __init__(self, folder: Path, streams: dict[str, StreamSchema], meta: dict[str, Any]):
        self.folder = folder
        self.db_path = folder / DB_NAME
        self.streams = streams
        self._meta = meta

    # ----- creating and opening ------------------------------------------------------------

    @classmethod
    def create(
        cls,
        folder: Path | str,
        session_id: str,
        participant_code: str,
        *,
        streams: Sequence[StreamSchema] | None = None,
        meta: Mapping[str, Any] | None = None,
        created_utc: str | None = None,
    ) -> SessionStore:
        """Create ``folder`` (must not exist) and its database.

        ``meta`` holds further JSON metadata (e.g. ``participant`` for
        non-identifying details, ``clock_origin_utc`` = wall clock at t_s = 0).
        """
        validate_session_id(session_id)
        validate_participant_code(participant_code)
        folder = Path(folder)
        streams = tuple(default_streams() if streams is None else streams)
        if len({s.name for s in streams}) != len(streams):
            raise StorageSchemaError("two streams share a name")
        try:
            folder.mkdir(mode=0o700)
        except FileExistsError:
            raise SessionExistsError(f"session folder {folder} already exists") from None
        all_meta = {
            **dict(meta or {}),
            "session_id": session_id,
            "participant_code": participant_code,
            "created_utc": created_utc or utc_now(),
            "software": software_versions(),
            "schema_version": SCHEMA_VERSION,
        }
        rows = [(k, dumps(v, field=f"meta {k!r}")) for k, v in all_meta.items()]
        conn = connect(folder / DB_NAME)
        try:
            conn.execute("PRAGMA synchronous=FULL")
            conn.execute("BEGIN IMMEDIATE")
            create_tables(conn, streams)
            conn.executemany("INSERT INTO meta (key, value_json) VALUES (?, ?)", rows)
            conn.execute("COMMIT")
        finally:
            conn.close()
        os.chmod(folder / DB_NAME, 0o600)
        return cls(folder, {s.name: s for s in streams}, all_meta)

    @classmethod
    def open(cls, folder: Path | str) -> SessionStore:
        """Open an existing session folder; SessionNotFoundError if it has no database."""
        folder = Path(folder)
        db = folder / DB_NAME
        if not db.is_file():
            raise SessionNotFoundError(f"no session database {db}")
        _roll_back_hot_journal(db)
        conn = connect(db, readonly=True)
        try:
            meta = {k: loads(v) for k, v in conn.execute("SELECT key, value_json FROM meta")}
            sql = "SELECT name, columns_json, fs_hz, description, kind FROM streams ORDER BY rowid"
            streams = {r[0]: StreamSchema.from_row(*r) for r in conn.execute(sql)}
            missing = missing_stream_indexes(conn, streams)
        except sqlite3.DatabaseError as exc:
            raise SessionNotFoundError(f"{db} is not a session database ({exc})") from None
        finally:
            conn.close()
        if meta.get("schema_version") != SCHEMA_VERSION:
            raise StorageSchemaError(
                f"{db}: schema_version {meta.get('schema_version')!r}, expected {SCHEMA_VERSION}"
            )
        if missing:
            # A session from before the span index: add it, so its range reads are index
            # lookups too. If the file cannot be written, reads stay the same, only slower.
            add_indexes(db, missing)
        return cls(folder, streams, meta)

    @property
    def session_id(self) -> str:
        return str(self._meta["session_id"])

    @property
    def participant_code(self) -> str:
        return str(self._meta["participant_code"])

    @property
    def info(self) -> SessionInfo:
        m = self._meta
        return SessionInfo(str(m["session_id"]), str(m["participant_code"]), str(m["created_utc"]))

    def writer(self, **kwargs: Any) -> SessionWriter:
        """A started :class:`SessionWriter` for this session (kwargs passed through)."""
        return SessionWriter(self, **kwargs)

    @contextlib.contextmanager
    def _reader(self) -> Iterator[sqlite3.Connection]:
        conn = connect(self.db_path, readonly=True)
        try:
            yield conn
        finally:
            conn.close()

    def _schema(self, stream: str) -> StreamSchema:
        try:
            return self.streams[stream]
        except KeyError:
            raise StorageSchemaError(
                f"session {self.session_id!r} has no stream {stream!r}; it has {list(self.streams)}"
            ) from None

    # ----- reading -------------------------------------------------------------------------

    def meta(self) -> dict[str, Any]:
        with self._reader() as c:
            return {k: loads(v) for k, v in c.execute("SELECT key, value_json FROM meta")}

    def read_stream(
        self,
        stream: str,
        t0: float | None = None,
        t1: float | None = None,
        columns: Sequence[str] | None = None,
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Samples with t0 <= t_s <= t1 [s] as ``(t_s, {column: array})``, in commit order."""
        schema = self._schema(stream)
        with self._reader() as c:
            return _read.read_stream(c, schema, t0=t0, t1=t1, columns=columns)

    def iter_stream(
        self,
        stream: str,
        chunk_rows: int = 65_536,
        *,
        t0: float | None = None,
        t1: float | None = None,
        columns: Sequence[str] | None = None,
    ) -> Iterator[tuple[np.ndarray, dict[str, np.ndarray]]]:
        """Stream ``(t_s, {column: array})`` batches of at most ``chunk_rows`` rows."""
        schema = self._schema(stream)
        with self._reader() as c:
            yield from _read.iter_stream(c, schema, chunk_rows, t0=t0, t1=t1, columns=columns)

    def stream_rows(self, stream: str) -> int:
        """Number of committed samples of ``stream``."""
        with self._reader() as c:
            sql = f"SELECT COALESCE(SUM(n_rows), 0) FROM {self._schema(stream).name}"
            return int(c.execute(sql).fetchone()[0])

    def iter_table(self, table: str, batch_rows: int = 10_000) -> Iterator[list[tuple]]:
        """Rows of a relational table (columns as in ``TABLE_BY_NAME``) in batches."""
        if table not in TABLE_BY_NAME:
            raise StorageSchemaError(f"no table {table!r}; tables: {sorted(TABLE_BY_NAME)}")
        with self._reader() as c:
            yield from _read.iter_rows(c, table, TABLE_BY_NAME[table].names, batch_rows)

    def _rows(self, sql: str, args: Sequence[Any] = ()) -> list[tuple]:
        with self._reader() as c:
            return c.execute(sql, args).fetchall()

    def events(self, kind: str | None = None) -> list[Event]:
        sql = "SELECT kind, t_s, block_index, trial_index, payload_json, id, wall_utc FROM events"
        rows = self._rows(
            sql + (" WHERE kind = ?" if kind else "") + " ORDER BY id", (kind,) if kind else ()
        )
        return [Event(r[0], r[1], r[2], r[3], loads(r[4]), r[5], r[6]) for r in rows]

    def trials(self) -> list[Trial]:
        rows = self._rows(
            "SELECT block_index, trial_index, outcome, start_t_s, end_t_s, method, condition,"
            " target_rad, target_width_rad, measures_json, attempt, id, wall_utc FROM trials"
            " ORDER BY id"
        )
        return [Trial(*r[:9], loads(r[9]) or {}, *r[10:]) for r in rows]

    def answers(self) -> list[Answer]:
        rows = self._rows(
            "SELECT questionnaire_id, block_index, item_id, value, shown_order, shown_at_utc,"
            " answered_at_utc, occasion, id FROM answers ORDER BY id"
        )
        return [Answer(*r) for r in rows]

    def models(self) -> list[Model]:
        rows = self._rows(
            "SELECT kind, parameters_json, name, bounds_json, info_json, t_s, sha256, id,"
            " created_utc FROM models ORDER BY id"
        )
        return [
            Model(r[0], loads(r[1]), r[2], loads(r[3]), loads(r[4]), r[5], r[6], r[7], r[8])
            for r in rows
        ]

    def blocks(self) -> list[BlockProgress]:
        rows = self._rows(
            "SELECT block_index, status, t_s, name, method, condition, n_trials, id, wall_utc"
            " FROM blocks ORDER BY id"
        )
        return [BlockProgress(*r) for r in rows]

    def protocol(self) -> Any:
        """The latest resolved protocol (parsed JSON), or None."""
        rows = self._rows("SELECT protocol_json FROM protocol ORDER BY id DESC LIMIT 1")
        return loads(rows[0][0]) if rows else None

    def sources(self) -> list[SourceSettings]:
        rows = self._rows("SELECT kind, settings_json, t_s, id, wall_utc FROM source ORDER BY id")
        return [SourceSettings(r[0], loads(r[1]), r[2], r[3], r[4]) for r in rows]

    def connection_events(self) -> list[ConnectionEvent]:
        rows = self._rows(
            "SELECT source_kind, kind, t_s, detail_json, id, wall_utc FROM connection_events"
            " ORDER BY id"
        )
        return [ConnectionEvent(r[0], r[1], r[2], loads(r[3]), r[4], r[5]) for r in rows]

    def integrity_check(self) -> str:
        """SQLite's ``PRAGMA integrity_check``: ``"ok"`` or the problems found."""
        with self._reader() as c:
            return integrity_check(c)

    # ----- recovery ------------------------------------------------------------------------

    def resume_point(self) -> ResumePoint:
        """Where to resume, without marking anything (read-only)."""
        with self._reader() as c:
            interrupted = _recover.interrupted_trials(c)
            return _recover.resume_point(c, list(self.streams), interrupted)

    def recover(self) -> ResumePoint:
        """Mark an interrupted trial (events + trials) durably and return the resume point.

        Call it on open, before starting a writer. Safe to call more than once.
        """
        conn = connect(self.db_path)
        try:
            return _recover.recover(conn, list(self.streams), utc_now())
        finally:
            conn.close()
