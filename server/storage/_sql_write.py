"""Turning records into database writes.

``prepare_*`` runs on the caller's thread: it validates the record and
serialises its JSON there, so a bad record fails at the call site and later
mutation of the caller's objects cannot change what is stored. It returns an
``Op``, a function the writer thread applies to its connection inside a
transaction.
"""

from __future__ import annotations

import math
import sqlite3
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from server.storage._errors import DuplicateAnswerError, StorageSchemaError
from server.storage._jsonutil import dumps, sha256_of
from server.storage._records import (
    TRIAL_END,
    Answer,
    BlockProgress,
    ConnectionEvent,
    Event,
    Model,
    SourceSettings,
    Trial,
)

Op = Callable[[sqlite3.Connection], Any]


class Statement:
    """An ``Op`` of exactly one INSERT; applied, it returns the new row's id.

    SQLite undoes a failed statement by itself and keeps the transaction, so the
    writer applies a ``Statement`` without the savepoint it wraps other ops in (two
    statements fewer per event on the writer thread).
    """

    __slots__ = ("params", "sql")

    def __init__(self, sql: str, params: tuple[Any, ...]) -> None:
        self.sql = sql
        self.params = params

    def __call__(self, conn: sqlite3.Connection) -> int | None:
        return conn.execute(self.sql, self.params).lastrowid


def _opt_json(value: Any, field: str) -> str | None:
    return None if value is None else dumps(value, field=field)


def _finite(value: float | None, field: str) -> float | None:
    """A finite float or None (SQL NULL)."""
    if value is None:
        return None
    x = float(value)
    if not math.isfinite(x):
        raise StorageSchemaError(f"{field} must be finite (or None), got {value!r}")
    return x


def _opt_int(value: int | None, field: str) -> int | None:
    return None if value is None else _int(value, field)


def _int(value: int, field: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise StorageSchemaError(f"{field} must be an integer, got {value!r}")
    return int(value)


def insert_sql(table: str, columns: Sequence[str]) -> str:
    """``INSERT INTO table (a, b) VALUES (?, ?)``."""
    return f"INSERT INTO {table} ({', '.join(columns)}) VALUES ({', '.join('?' * len(columns))})"


def _text(value: object, field: str) -> str:
    if not isinstance(value, str) or not value:
        raise StorageSchemaError(f"{field} must be a non-empty string, got {value!r}")
    return value


_CHUNK_COLUMNS = ("t0_s", "t1_s", "n_rows", "t_blob", "data_blob")
_CHUNK_SQL: dict[str, str] = {}  # stream -> its chunk INSERT


def _blob(x: np.ndarray) -> bytes | memoryview:
    """``x``'s bytes in C order as little-endian float64: the array itself when it is
    so already (SQLite copies it when binding), else a converted copy."""
    if x.dtype == _LE_F64 and x.flags.c_contiguous:
        return x.data.cast("B")
    return x.astype(_LE_F64, copy=False).tobytes()


_LE_F64 = np.dtype("<f8")


def insert_chunk(
    conn: sqlite3.Connection, stream: str, t_s: np.ndarray, values: np.ndarray
) -> float:
    """One chunk row: ``t_s`` (n,) and ``values`` (columns, n), both float64; the blob
    holds ``values`` column by column whatever its memory layout (a transposed view of
    row-major rows is copied into that order). Returns the chunk's largest time
    ``t1_s`` [s], as stored."""
    sql = _CHUNK_SQL.get(stream)
    if sql is None:  # built once per stream, not per chunk
        sql = _CHUNK_SQL[stream] = insert_sql(stream, _CHUNK_COLUMNS)
    t1_s = float(t_s.max())
    conn.execute(sql, (float(t_s.min()), t1_s, int(t_s.shape[0]), _blob(t_s), _blob(values)))
    return t1_s


INSERT_EVENT = insert_sql(
    "events", ("t_s", "wall_utc", "kind", "block_index", "trial_index", "payload_json")
)


def event_params(ev: Event, wall_utc: str) -> tuple[Any, ...]:
    kind = _text(ev.kind, "event kind")
    t_s, block_index, trial_index, payload = ev.t_s, ev.block_index, ev.trial_index, ev.payload
    # the checks' field names are formatted only for a value that needs checking (the
    # common event has a float time, int or no indices: an f-string each was most of
    # this function's cost)
    if t_s is not None and (type(t_s) is not float or not math.isfinite(t_s)):
        t_s = _finite(t_s, f"event {kind!r} t_s")
    if block_index is not None and type(block_index) is not int:
        block_index = _int(block_index, f"event {kind!r} block_index")
    if trial_index is not None and type(trial_index) is not int:
        trial_index = _int(trial_index, f"event {kind!r} trial_index")
    return (
        t_s,
        wall_utc,
        kind,
        block_index,
        trial_index,
        None if payload is None else _event_json(payload, kind),
    )


def _event_json(payload: Any, kind: str) -> str:
    try:
        return dumps(payload)
    except ValueError:  # again, to name the field (the same text fails the same way)
        return dumps(payload, field=f"event {kind!r} payload")


def prepare_event(ev: Event, wall_utc: str) -> Op:
    return Statement(INSERT_EVENT, event_params(ev, wall_utc))


def _next_attempt(conn: sqlite3.Connection, block_index: int, trial_index: int) -> int:
    row = conn.execute(
        "SELECT MAX(attempt) FROM trials WHERE block_index = ? AND trial_index = ?",
        (block_index, trial_index),
    ).fetchone()
    return 0 if row[0] is None else int(row[0]) + 1


def trial_params(tr: Trial, wall_utc: str) -> dict[str, Any]:
    if tr.method not in (None, "M", "B"):
        raise StorageSchemaError(f"trial method must be 'M', 'B' or None, got {tr.method!r}")
    return {
        "block_index": _int(tr.block_index, "trial block_index"),
        "trial_index": _int(tr.trial_index, "trial trial_index"),
        "attempt": _opt_int(tr.attempt, "trial attempt"),
        "method": tr.method,
        "condition": tr.condition,
        "target_rad": _finite(tr.target_rad, "trial target_rad"),
        "target_width_rad": _finite(tr.target_width_rad, "trial target_width_rad"),
        "start_t_s": _finite(tr.start_t_s, "trial start_t_s"),
        "end_t_s": _finite(tr.end_t_s, "trial end_t_s"),
        "outcome": _text(tr.outcome, "trial outcome"),
        "measures_json": dumps(tr.measures, field="trial measures"),
        "wall_utc": wall_utc,
    }


def insert_trial(conn: sqlite3.Connection, p: dict[str, Any]) -> int:
    """Insert a prepared trial row (attempt assigned if None); returns the attempt."""
    row = dict(p)
    if row["attempt"] is None:
        row["attempt"] = _next_attempt(conn, row["block_index"], row["trial_index"])
    conn.execute(insert_sql("trials", list(row)), tuple(row.values()))
    return int(row["attempt"])


def prepare_trial_end(tr: Trial, wall_utc: str) -> Op:
    """The trial row and its ``trial_end`` event, in one step (both or neither)."""
    p = trial_params(tr, wall_utc)
    ev = Event(TRIAL_END, tr.end_t_s, tr.block_index, tr.trial_index, {"outcome": tr.outcome})
    ev_params = event_params(ev, wall_utc)

    def op(conn: sqlite3.Connection) -> int:
        attempt = insert_trial(conn, p)
        conn.execute(INSERT_EVENT, ev_params)
        return attempt

    return op


def prepare_model(m: Model, wall_utc: str) -> tuple[Op, str]:
    """Returns the op and the SHA-256 of the canonical parameters JSON."""
    if m.kind not in ("M", "B"):
        raise StorageSchemaError(f"model kind must be 'M' or 'B', got {m.kind!r}")
    params_json = dumps(m.parameters, field="model parameters")
    digest = sha256_of(params_json)
    if m.sha256 is not None and m.sha256 != digest:
        raise StorageSchemaError(
            f"model sha256 {m.sha256} does not match its parameters (computed {digest})"
        )
    row = (
        m.kind,
        m.name,
        params_json,
        digest,
        _opt_json(m.bounds, "model bounds"),
        _opt_json(m.info, "model info"),
        _finite(m.t_s, "model t_s"),
        wall_utc,
    )
    sql = insert_sql(
        "models",
        (
            "kind",
            "name",
            "parameters_json",
            "sha256",
            "bounds_json",
            "info_json",
            "t_s",
            "created_utc",
        ),
    )
    return (lambda conn: conn.execute(sql, row).lastrowid), digest


def prepare_answers(answers: Sequence[Answer]) -> Op:
    """All items of one submission; a duplicate rejects the whole submission."""
    rows = []
    for a in answers:
        qid = _text(a.questionnaire_id, "answer questionnaire_id")
        item = _text(a.item_id, f"answer {qid}/{a.item_id!r} item_id")
        if not isinstance(a.value, str):
            raise StorageSchemaError(f"answer {qid}/{item} value must be a string")
        rows.append(
            (
                qid,
                _int(a.block_index, "answer block_index"),
                _int(a.occasion, "answer occasion"),
                item,
                a.value,
                _int(a.shown_order, "answer shown_order"),
                _text(a.shown_at_utc, "answer shown_at_utc"),
                _text(a.answered_at_utc, "answer answered_at_utc"),
            )
        )
    sql = insert_sql(
        "answers",
        (
            "questionnaire_id",
            "block_index",
            "occasion",
            "item_id",
            "value",
            "shown_order",
            "shown_at_utc",
            "answered_at_utc",
        ),
    )

    def op(conn: sqlite3.Connection) -> int:
        for r in rows:
            try:
                conn.execute(sql, r)
            except sqlite3.IntegrityError:
                raise DuplicateAnswerError(
                    f"questionnaire {r[0]!r} item {r[3]!r} was already answered for block"
                    f" {r[1]} (occasion {r[2]}); the submission was not stored"
                ) from None
        return len(rows)

    return op


def prepare_block(b: BlockProgress, wall_utc: str) -> Op:
    if b.status not in ("started", "completed", "interrupted", "resumed"):
        raise StorageSchemaError(
            f"block status {b.status!r} is not one of started, completed, interrupted, resumed"
        )
    row = (
        _int(b.block_index, "block_index"),
        b.name,
        b.method,
        b.condition,
        b.status,
        _opt_int(b.n_trials, "block n_trials"),
        _finite(b.t_s, "block t_s"),
        wall_utc,
    )
    sql = insert_sql(
        "blocks",
        ("block_index", "name", "method", "condition", "status", "n_trials", "t_s", "wall_utc"),
    )
    return Statement(sql, row)


def prepare_protocol(protocol: Any, wall_utc: str) -> tuple[Op, str]:
    text = dumps(protocol, field="protocol")
    digest = sha256_of(text)
    sql = insert_sql("protocol", ("wall_utc", "sha256", "protocol_json"))
    return (lambda conn: conn.execute(sql, (wall_utc, digest, text)).lastrowid), digest


def prepare_source(s: SourceSettings, wall_utc: str) -> Op:
    row = (
        _finite(s.t_s, "source t_s"),
        wall_utc,
        _text(s.kind, "source kind"),
        dumps(s.settings, field="source settings"),
    )
    return Statement(insert_sql("source", ("t_s", "wall_utc", "kind", "settings_json")), row)


def prepare_connection(c: ConnectionEvent, wall_utc: str) -> Op:
    row = (
        _finite(c.t_s, "connection t_s"),
        wall_utc,
        _text(c.source_kind, "connection source_kind"),
        _text(c.kind, "connection kind"),
        _opt_json(c.detail, "connection detail"),
    )
    sql = insert_sql("connection_events", ("t_s", "wall_utc", "source_kind", "kind", "detail_json"))
    return Statement(sql, row)
