"""The access-control database ``<data_dir>/auth.sqlite``: accounts, web sessions, links.

Kept apart from the session databases (which hold research data only). One short
connection per operation, so it is safe from any thread; WAL and a busy timeout
let concurrent requests wait briefly instead of failing. The file is mode 0600.
"""

from __future__ import annotations

import contextlib
import os
import sqlite3
from collections.abc import Iterator
from pathlib import Path

_SCHEMA = (
    """CREATE TABLE IF NOT EXISTS users (
        name TEXT PRIMARY KEY,
        password_hash TEXT NOT NULL,
        created_utc TEXT NOT NULL,
        updated_utc TEXT NOT NULL
    )""",
    """CREATE TABLE IF NOT EXISTS web_sessions (
        id_sha256 TEXT PRIMARY KEY,
        user_name TEXT NOT NULL REFERENCES users(name) ON DELETE CASCADE,
        csrf TEXT NOT NULL,
        created_s REAL NOT NULL,
        last_seen_s REAL NOT NULL
    )""",
    """CREATE TABLE IF NOT EXISTS links (
        id INTEGER PRIMARY KEY AUTOINCREMENT,
        token TEXT NOT NULL UNIQUE,
        role TEXT NOT NULL CHECK (role IN ('participant', 'observer')),
        session_id TEXT,
        label TEXT NOT NULL DEFAULT '',
        created_utc TEXT NOT NULL,
        created_by TEXT NOT NULL DEFAULT '',
        confirmed_utc TEXT,
        revoked_utc TEXT
    )""",
    "CREATE INDEX IF NOT EXISTS links_session ON links (session_id)",
)


class AuthDb:
    """Opens ``path`` (creating it and its schema) and hands out short connections."""

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        new = not self.path.exists()
        conn = sqlite3.connect(self.path, timeout=10.0, isolation_level=None)
        try:
            if new:
                os.chmod(self.path, 0o600)
            conn.execute("PRAGMA journal_mode=WAL")
        finally:
            conn.close()
        with self.connect() as c:
            for stmt in _SCHEMA:
                c.execute(stmt)
            # Added later: a one-time password must be changed at the first login.
            cols = {row[1] for row in c.execute("PRAGMA table_info(users)")}
            if "must_change_password" not in cols:
                c.execute(
                    "ALTER TABLE users ADD COLUMN must_change_password INTEGER NOT NULL DEFAULT 0"
                )

    @contextlib.contextmanager
    def connect(self) -> Iterator[sqlite3.Connection]:
        """A connection in a transaction: committed on success, rolled back on error."""
        conn = sqlite3.connect(self.path, timeout=10.0, isolation_level=None)
        try:
            conn.execute("PRAGMA foreign_keys=ON")
            conn.execute("BEGIN IMMEDIATE")
            try:
                yield conn
            except BaseException:
                conn.execute("ROLLBACK")
                raise
            conn.execute("COMMIT")
        finally:
            conn.close()
