"""The session database's relational tables: columns, SQL types and units in one place.

The DDL, the export's ``metadata.json`` and ``docs/storage.md`` all come from
these specs, so a unit cannot be documented in one place and differ in another.
Times: ``t_s`` columns are seconds on the session clock (the runtime's monotonic
clock, 0 at session start); ``*_utc`` columns are ISO 8601 wall-clock UTC.
"""

from __future__ import annotations

from dataclasses import dataclass

SCHEMA_VERSION = 1


@dataclass(frozen=True, slots=True)
class TableColumn:
    name: str
    sql: str  # SQL type and column constraints
    unit: str
    description: str


@dataclass(frozen=True, slots=True)
class TableSpec:
    name: str
    columns: tuple[TableColumn, ...]
    constraints: tuple[str, ...] = ()
    indexes: tuple[str, ...] = ()  # column lists, one index each
    description: str = ""

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.columns)

    def ddl(self) -> list[str]:
        body = ",\n  ".join([f"{c.name} {c.sql}" for c in self.columns] + list(self.constraints))
        out = [f"CREATE TABLE IF NOT EXISTS {self.name} (\n  {body}\n)"]
        for i, cols in enumerate(self.indexes):
            out.append(f"CREATE INDEX IF NOT EXISTS {self.name}_ix{i} ON {self.name} ({cols})")
        return out


def _c(name: str, sql: str, unit: str, description: str) -> TableColumn:
    return TableColumn(name, sql, unit, description)


_ID = _c("id", "INTEGER PRIMARY KEY", "1", "row id, increasing in commit order")
_T = _c("t_s", "REAL", "s", "session clock")
_WALL = _c("wall_utc", "TEXT NOT NULL", "ISO 8601 UTC", "wall clock when queued")

TABLES: tuple[TableSpec, ...] = (
    TableSpec(
        "meta",
        (
            _c("key", "TEXT PRIMARY KEY", "-", "metadata key (see docs/storage.md)"),
            _c("value_json", "TEXT NOT NULL", "JSON", "metadata value"),
        ),
        description="session and participant metadata, software versions, created time",
    ),
    TableSpec(
        "protocol",
        (
            _ID,
            _WALL,
            _c("sha256", "TEXT NOT NULL", "hex", "SHA-256 of protocol_json"),
            _c("protocol_json", "TEXT NOT NULL", "JSON", "resolved protocol (latest row wins)"),
        ),
        description="the resolved protocol",
    ),
    TableSpec(
        "source",
        (
            _ID,
            _T,
            _WALL,
            _c("kind", "TEXT NOT NULL", "-", "source kind (synthetic, lsl, replay, myo, ...)"),
            _c("settings_json", "TEXT NOT NULL", "JSON", "source settings (latest row wins)"),
        ),
        description="EMG source settings",
    ),
    TableSpec(
        "connection_events",
        (
            _ID,
            _T,
            _WALL,
            _c("source_kind", "TEXT NOT NULL", "-", "source kind"),
            _c("kind", "TEXT NOT NULL", "-", "connected | disconnected | error | ..."),
            _c("detail_json", "TEXT", "JSON", "details"),
        ),
        description="source connection events",
    ),
    TableSpec(
        "streams",
        (
            _c("name", "TEXT PRIMARY KEY", "-", "stream name = its chunk table"),
            _c("kind", "TEXT NOT NULL", "-", "emg | features | state | misc"),
            _c("fs_hz", "REAL", "Hz", "nominal sampling rate (NULL if irregular)"),
            _c("columns_json", "TEXT NOT NULL", "JSON", "[{name, unit, description}]"),
            _c("description", "TEXT NOT NULL", "-", "what the stream holds"),
        ),
        description="declared sample streams",
    ),
    TableSpec(
        "events",
        (
            _ID,
            _T,
            _WALL,
            _c("kind", "TEXT NOT NULL", "-", "event kind (trial_start, trial_end, cue, ...)"),
            _c("block_index", "INTEGER", "1", "protocol block index"),
            _c("trial_index", "INTEGER", "1", "trial index within the block"),
            _c("payload_json", "TEXT", "JSON", "event details"),
        ),
        indexes=("kind",),
        description="events, append-only, committed durably",
    ),
    TableSpec(
        "trials",
        (
            _ID,
            _c("block_index", "INTEGER NOT NULL", "1", "protocol block index"),
            _c("trial_index", "INTEGER NOT NULL", "1", "trial index within the block, 0-based"),
            _c("attempt", "INTEGER NOT NULL", "1", "0 first run, +1 per re-run after interruption"),
            _c("method", "TEXT CHECK (method IS NULL OR method IN ('M','B'))", "-", "M | B"),
            _c("condition", "TEXT", "-", "condition label (e.g. force field on/off)"),
            _c("target_rad", "REAL", "rad", "target centre"),
            _c("target_width_rad", "REAL", "rad", "target width W"),
            _c("start_t_s", "REAL", "s", "trial start, session clock"),
            _c("end_t_s", "REAL", "s", "trial end, session clock"),
            _c("outcome", "TEXT NOT NULL", "-", "success | timeout | interrupted | ..."),
            _c("measures_json", "TEXT", "JSON", "per-trial measures (SR, TR, PE, ...) in SI"),
            _WALL,
        ),
        constraints=("UNIQUE (block_index, trial_index, attempt)",),
        description="trials and their outcomes, one row per finished (or interrupted) trial",
    ),
    TableSpec(
        "models",
        (
            _ID,
            _c("kind", "TEXT NOT NULL CHECK (kind IN ('M','B'))", "-", "M | B"),
            _c("name", "TEXT NOT NULL", "-", "label"),
            _c("parameters_json", "TEXT NOT NULL", "JSON", "parameters (SI units in names)"),
            _c("sha256", "TEXT NOT NULL", "hex", "SHA-256 of parameters_json"),
            _c("bounds_json", "TEXT", "JSON", "parameter bounds used in training"),
            _c("info_json", "TEXT", "JSON", "training information (cost, evaluations, data)"),
            _T,
            _c("created_utc", "TEXT NOT NULL", "ISO 8601 UTC", "when stored"),
        ),
        description="trained models",
    ),
    TableSpec(
        "answers",
        (
            _ID,
            _c("questionnaire_id", "TEXT NOT NULL", "-", "questionnaire id in the protocol"),
            _c("block_index", "INTEGER NOT NULL", "1", "block after which it was shown"),
            _c("occasion", "INTEGER NOT NULL", "1", "n-th showing within the block, 0-based"),
            _c("item_id", "TEXT NOT NULL", "-", "item id (Q1..Q6)"),
            _c("value", "TEXT NOT NULL", "-", "option id or free text"),
            _c("shown_order", "INTEGER NOT NULL", "1", "position of the item as shown, 0-based"),
            _c("shown_at_utc", "TEXT NOT NULL", "ISO 8601 UTC", "when the form was shown"),
            _c("answered_at_utc", "TEXT NOT NULL", "ISO 8601 UTC", "when it was submitted"),
        ),
        constraints=("UNIQUE (questionnaire_id, block_index, occasion, item_id)",),
        description="questionnaire answers; a duplicate submission is rejected",
    ),
    TableSpec(
        "blocks",
        (
            _ID,
            _c("block_index", "INTEGER NOT NULL", "1", "protocol block index"),
            _c("name", "TEXT", "-", "block name in the protocol"),
            _c("method", "TEXT", "-", "M | B"),
            _c("condition", "TEXT", "-", "condition label"),
            _c(
                "status",
                "TEXT NOT NULL CHECK (status IN ('started','completed','interrupted','resumed'))",
                "-",
                "progress step",
            ),
            _c("n_trials", "INTEGER", "1", "planned trials in the block"),
            _T,
            _WALL,
        ),
        indexes=("block_index",),
        description="block progress log (latest row per block is its state), for resume",
    ),
)

TABLE_BY_NAME: dict[str, TableSpec] = {t.name: t for t in TABLES}

STREAM_CHUNK_COLUMNS: tuple[TableColumn, ...] = (
    _c("seq", "INTEGER PRIMARY KEY", "1", "chunk number, increasing in commit order"),
    _c("t0_s", "REAL NOT NULL", "s", "smallest t_s in the chunk"),
    _c("t1_s", "REAL NOT NULL", "s", "largest t_s in the chunk"),
    _c("n_rows", "INTEGER NOT NULL", "1", "samples in the chunk"),
    _c("t_blob", "BLOB NOT NULL", "s", "t_s of each sample, float64 little-endian"),
    _c("data_blob", "BLOB NOT NULL", "-", "columns x samples, float64 little-endian, row-major"),
)


# A chunk's time span [s]. Its index makes the stream's largest span one b-tree lookup
# (SQLite answers MAX over an indexed expression from the index), which bounds how far
# before a range's start an overlapping chunk can start (see _read._select_chunks).
CHUNK_SPAN_SQL = "t1_s - t0_s"


def stream_table(name: str) -> TableSpec:
    """Chunk table of a stream: one row per committed chunk (~50 ms of samples).

    Sessions stored before the span index (``_ix2``) have only the first two; opening
    them adds it (``SessionStore.open``), and reads are the same without it.
    """
    return TableSpec(name, STREAM_CHUNK_COLUMNS, indexes=("t0_s", "t1_s", CHUNK_SPAN_SQL))
