"""How a session writer's connection commits: the live server's durability, or less.

The live server (DESIGN §4) keeps WAL, ``synchronous=NORMAL`` for sample-only commits
and ``FULL`` for commits holding records, and SQLite's checkpoint every 1000 pages: a
killed server loses at most ~100 ms of samples and no record whose future resolved.

An in-silico session (the headless engine on a fake clock) needs less: a crashed task
is rerun (Dask retries it) and continues its session from what was committed, and the
session can always be simulated again from its settings and seed. Its writer skips
every fsync (``synchronous=OFF``) and uses a rollback journal (``TRUNCATE``) instead of
WAL, so each page is written once. Both still survive a killed process (the pages and
the journal are in the OS page cache; the next open rolls an interrupted commit back,
``SessionStore.open``), not a power cut or an OS crash, which can leave the file
corrupt: then the task is run again from scratch. In a rollback journal a reader
blocks the writer's commit while it reads (WAL readers never do); nothing reads a
headless session while it runs but the demo's short look-ups, which wait at most the
busy timeout. It commits every 200 ms instead of 50 ms: a kill loses that much more
work, which the rerun does again. The stored rows are the same; only how they reach
the disk differs.
"""

from __future__ import annotations

import contextlib
import sqlite3
from dataclasses import dataclass

_SYNC = ("OFF", "NORMAL", "FULL")
_JOURNALS = ("WAL", "TRUNCATE", "DELETE", "MEMORY")  # not OFF: ROLLBACK TO would be undefined


@dataclass(frozen=True, slots=True)
class WriteSettings:
    """A writer connection's SQLite settings.

    ``sync_samples`` / ``sync_records``: ``PRAGMA synchronous`` of a commit without /
    with durable records. ``journal_mode``: the writer's journal (the file is WAL again
    when the writer closes). ``wal_autocheckpoint_pages``: pages of WAL between
    automatic checkpoints (SQLite's default is 1000, 8 MB at 8 kB pages).
    ``cache_kib``: the connection's page cache [KiB] (SQLite's default 2000).
    ``commit_interval_s``: the writer's commit period [s] (a kill loses about this
    much more than what was still queued).
    """

    name: str
    sync_samples: str = "NORMAL"
    sync_records: str = "FULL"
    journal_mode: str = "WAL"
    wal_autocheckpoint_pages: int = 1000
    cache_kib: int = 2000
    commit_interval_s: float = 0.05

    def __post_init__(self) -> None:
        for field in ("sync_samples", "sync_records"):
            if getattr(self, field) not in _SYNC:
                raise ValueError(f"{field}: one of {_SYNC}, got {getattr(self, field)!r}")
        if self.journal_mode not in _JOURNALS:
            raise ValueError(f"journal_mode: one of {_JOURNALS}, got {self.journal_mode!r}")
        if self.wal_autocheckpoint_pages < 0 or self.cache_kib < 1:
            raise ValueError("wal_autocheckpoint_pages must be >= 0 and cache_kib >= 1")
        if not self.commit_interval_s > 0:
            raise ValueError(f"commit_interval_s must be > 0, got {self.commit_interval_s}")

    def sync_of(self, records: bool) -> str:
        """The ``synchronous`` mode of a commit that holds records (True) or not."""
        return self.sync_records if records else self.sync_samples

    def apply(self, conn: sqlite3.Connection) -> None:
        """Set these on a fresh writer connection (``connect`` left it WAL, NORMAL).

        Leaving WAL needs the file to itself: if another connection holds it past the
        busy timeout, the writer stays in WAL (the live journal; the same rows, only
        more written) rather than fail the session; ``read_back`` shows which it got.
        """
        if self.journal_mode != "WAL":
            with contextlib.suppress(sqlite3.OperationalError):  # locked: stay WAL
                conn.execute(f"PRAGMA journal_mode={self.journal_mode}")
        conn.execute(f"PRAGMA synchronous={self.sync_samples}")
        conn.execute(f"PRAGMA wal_autocheckpoint={self.wal_autocheckpoint_pages}")
        conn.execute(f"PRAGMA cache_size=-{self.cache_kib}")

    def restore(self, conn: sqlite3.Connection) -> None:
        """Before the writer closes: the file back in WAL mode, as a live one is (the
        journal mode is stored in the file only for WAL). A reader holding the file past
        the busy timeout leaves it as it is: the next writer sets WAL again."""
        if self.journal_mode != "WAL":
            with contextlib.suppress(sqlite3.OperationalError):
                conn.execute("PRAGMA journal_mode=WAL")


# The live server's settings (DESIGN §4; never changed for a live session).
LIVE_WRITES = WriteSettings("live")

# An in-silico session's: a rollback journal (each page written once, to the file; WAL
# writes it to the WAL and again at a checkpoint), no fsync, and a commit every 200 ms
# (each commit journals and rewrites the last pages of every table and index it adds
# to; 200 ms is 30 s of session time at 150x real time, redone by a rerun task).
# ``bench handoff``, the writer thread's CPU per 16 ms tick: the journal and no fsync
# 10.9-13.9 -> 6.3-8.5 us (WAL without fsync alone gave about a fifth of that), the
# 200 ms commits 9.4-15.9 -> 5.8-7.9 us beside 50 ms ones; a larger page cache,
# checkpoint interval or chunk nothing measurable, one checkpoint at close more
# (benchmarks/RESULTS.md).
INSILICO_WRITES = WriteSettings(
    "insilico", sync_samples="OFF", sync_records="OFF", journal_mode="TRUNCATE",
    commit_interval_s=0.2,
)  # fmt: skip

WRITE_MODES: dict[str, WriteSettings] = {s.name: s for s in (LIVE_WRITES, INSILICO_WRITES)}


def write_settings(mode: str | WriteSettings) -> WriteSettings:
    """The settings of a mode name (``"live"``, ``"insilico"``) or the settings given."""
    if isinstance(mode, WriteSettings):
        return mode
    try:
        return WRITE_MODES[mode]
    except KeyError:
        raise ValueError(f"write mode {mode!r}: one of {sorted(WRITE_MODES)}") from None


def read_back(conn: sqlite3.Connection) -> dict[str, str]:
    """What the connection runs with, as SQLite reports it (tests compare these)."""
    out = {}
    for pragma in ("journal_mode", "synchronous", "wal_autocheckpoint", "cache_size"):
        out[pragma] = str(conn.execute(f"PRAGMA {pragma}").fetchone()[0]).lower()
    return out
