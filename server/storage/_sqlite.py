"""Opening a session database: WAL, explicit transactions, durability per transaction.

In WAL mode ``synchronous=NORMAL`` makes a commit survive a killed process (the
WAL frames are in the OS page cache once the commit returns) but not a power
loss; ``synchronous=FULL`` also fsyncs the WAL on commit, so the commit survives
a power loss or OS crash. Samples use NORMAL; events, trials, answers and models
use FULL (see ``_writer``).
"""

from __future__ import annotations

import platform
import sqlite3
from collections.abc import Iterable
from datetime import UTC, datetime
from pathlib import Path

from server.storage._schema import StreamSchema
from server.storage._tables import TABLES, stream_table

PAGE_SIZE = 8192  # fewer overflow pages for ~8-16 kB chunk blobs (set before the first table)


def software_versions() -> dict[str, str]:
    """Versions recorded with every session and writer start."""
    import numpy as np

    from server import __version__

    return {
        "impedance_lab": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "sqlite": sqlite3.sqlite_version,
    }


def utc_now() -> str:
    """Wall clock now, ISO 8601 UTC with microseconds."""
    return datetime.now(UTC).isoformat(timespec="microseconds")


def connect(db_path: Path, *, readonly: bool = False) -> sqlite3.Connection:
    """Open ``db_path`` in autocommit mode (explicit BEGIN/COMMIT) with WAL and NORMAL sync."""
    if readonly:
        conn = sqlite3.connect(
            f"{db_path.as_uri()}?mode=ro", uri=True, isolation_level=None, check_same_thread=False
        )
    else:
        conn = sqlite3.connect(db_path, isolation_level=None, check_same_thread=False)
        conn.execute(f"PRAGMA page_size={PAGE_SIZE}")  # no-op once the file has tables
        mode = conn.execute("PRAGMA journal_mode=WAL").fetchone()[0]
        if str(mode).lower() != "wal":
            conn.close()
            raise OSError(f"{db_path}: cannot switch to WAL journal mode (got {mode!r})")
        conn.execute("PRAGMA synchronous=NORMAL")
    conn.execute("PRAGMA busy_timeout=10000")
    return conn


def create_tables(conn: sqlite3.Connection, streams: Iterable[StreamSchema]) -> None:
    """Create all relational tables and one chunk table per stream (inside a transaction)."""
    for spec in TABLES:
        for stmt in spec.ddl():
            conn.execute(stmt)
    for s in streams:
        for stmt in stream_table(s.name).ddl():
            conn.execute(stmt)
        conn.execute(
            "INSERT INTO streams (name, kind, fs_hz, columns_json, description)"
            " VALUES (?, ?, ?, ?, ?)",
            (s.name, s.kind, s.fs_hz, s.to_json(), s.description),
        )


def missing_stream_indexes(conn: sqlite3.Connection, streams: Iterable[str]) -> list[str]:
    """``CREATE INDEX`` statements for the chunk-table indexes ``streams`` lack (a session
    stored by an earlier version has no span index); empty when all are there."""
    have = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'index'")}
    out = []
    for name in streams:
        spec = stream_table(name)
        for i, stmt in enumerate(spec.ddl()[1:]):
            if f"{name}_ix{i}" not in have:
                out.append(stmt)
    return out


def add_indexes(db_path: Path, statements: list[str]) -> bool:
    """Run ``statements`` (``CREATE INDEX IF NOT EXISTS``) in one transaction; False if
    the database cannot be written (read-only file or folder, locked past the timeout).

    Only indexes are added: no stored row changes, and a failure leaves the file as it
    was (the transaction rolls back).
    """
    try:
        conn = connect(db_path)
    except (sqlite3.Error, OSError):
        return False
    try:
        conn.execute("BEGIN IMMEDIATE")
        for stmt in statements:
            conn.execute(stmt)
        conn.execute("COMMIT")
        return True
    except (sqlite3.Error, OSError):
        if conn.in_transaction:
            conn.execute("ROLLBACK")
        return False
    finally:
        conn.close()


def integrity_check(conn: sqlite3.Connection) -> str:
    """``"ok"`` or SQLite's list of problems."""
    rows = conn.execute("PRAGMA integrity_check").fetchall()
    return "\n".join(str(r[0]) for r in rows)
