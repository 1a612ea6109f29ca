"""Export of every table to CSV or parquet, one file each, plus ``metadata.json`` with units.

Streams are read and written in batches of ``chunk_rows`` rows, relational
tables in batches of 10 000 rows, so memory stays bounded by the batch size,
not the session length.

CSV only: a text cell that begins with ``=``, ``+``, ``-``, ``@``, a tab or a
carriage return gets a leading single quote (OWASP's rule against CSV injection:
a spreadsheet would otherwise run ``=HYPERLINK(...)`` typed as a free-text answer).
Numeric columns are never touched, and parquet keeps the raw text.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from server import __version__
from server.storage._paths import safe_join
from server.storage._schema import StreamSchema
from server.storage._sinks import TableSink
from server.storage._sqlite import utc_now
from server.storage._store import SessionStore
from server.storage._tables import TABLES, TableSpec

EXPORTED_TABLES = tuple(t for t in TABLES if t.name != "streams")  # streams -> metadata.json


def _arrow_type(sql: str) -> pa.DataType:
    head = sql.split()[0].upper()
    return {"INTEGER": pa.int64(), "REAL": pa.float64()}.get(head, pa.string())


def table_schema(spec: TableSpec) -> pa.Schema:
    return pa.schema([pa.field(c.name, _arrow_type(c.sql)) for c in spec.columns])


def stream_arrow_schema(schema: StreamSchema) -> pa.Schema:
    return pa.schema([pa.field(n, pa.float64()) for n in ("t_s", *schema.names)])


def stream_batch(t: np.ndarray, cols: dict[str, np.ndarray], schema: pa.Schema) -> pa.RecordBatch:
    arrays = [pa.array(t), *(pa.array(cols[n]) for n in schema.names[1:])]
    return pa.RecordBatch.from_arrays(arrays, schema=schema)


def rows_batch(rows: list[tuple], schema: pa.Schema) -> pa.RecordBatch:
    """A record batch from SQL rows (tuples in ``schema`` column order)."""
    cols = list(zip(*rows, strict=True))
    return pa.RecordBatch.from_arrays(
        [pa.array(c, type=f.type) for c, f in zip(cols, schema, strict=True)], schema=schema
    )


# A cell a spreadsheet would evaluate: formula, DDE (+cmd|...), @-function, or one
# hidden behind a leading tab / carriage return.
_FORMULA_START = r"^([=+\-@\t\r])"


def neutralise_formulas(batch: pa.RecordBatch) -> pa.RecordBatch:
    """``batch`` with a single quote before every text cell that starts a formula."""
    arrays = [
        pc.replace_substring_regex(
            col, pattern=_FORMULA_START, replacement=r"'\1", max_replacements=1
        )
        if pa.types.is_string(col.type)
        else col
        for col in batch.columns
    ]
    return pa.RecordBatch.from_arrays(arrays, schema=batch.schema)


def _units_entry(file: str, rows: int, description: str, cols: list[tuple[str, str, str]]):
    return {
        "file": file,
        "rows": rows,
        "description": description,
        "columns": {n: {"unit": u, "description": d} for n, u, d in cols},
    }


def export_tables(
    store: SessionStore, fmt: str, out_dir: Path, chunk_rows: int = 16_384
) -> list[Path]:
    """Write ``<table>.<fmt>`` for every table and stream, then ``metadata.json``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    tables: dict[str, Any] = {}
    for spec in EXPORTED_TABLES:
        schema = table_schema(spec)
        path = safe_join(out_dir, f"{spec.name}.{fmt}")
        with TableSink(path, schema, fmt) as sink:  # type: ignore[arg-type]
            for rows in store.iter_table(spec.name):
                batch = rows_batch(rows, schema)
                sink.write(neutralise_formulas(batch) if fmt == "csv" else batch)
        written.append(path)
        cols = [(c.name, c.unit, c.description) for c in spec.columns]
        tables[spec.name] = _units_entry(path.name, sink.rows, spec.description, cols)
    for name, sschema in store.streams.items():
        schema = stream_arrow_schema(sschema)
        path = safe_join(out_dir, f"{name}.{fmt}")
        with TableSink(path, schema, fmt) as sink:  # type: ignore[arg-type]
            for t, cols_ in store.iter_stream(name, chunk_rows):
                sink.write(stream_batch(t, cols_, schema))
        written.append(path)
        cols = [("t_s", "s", "session clock")] + [
            (c.name, c.unit, c.description) for c in sschema.columns
        ]
        entry = _units_entry(path.name, sink.rows, sschema.description, cols)
        tables[name] = {**entry, "stream": True, "kind": sschema.kind, "fs_hz": sschema.fs_hz}
    written.append(write_metadata(store, fmt, out_dir, tables))
    return written


def write_metadata(store: SessionStore, fmt: str, out_dir: Path, tables: dict[str, Any]) -> Path:
    doc = {
        "session_id": store.session_id,
        "participant_code": store.participant_code,
        "format": fmt,
        "exported_utc": utc_now(),
        "exported_by": {"impedance_lab": __version__},
        "time_base": "t_s columns: seconds on the session clock; *_utc: ISO 8601 UTC",
        "meta": store.meta(),
        "tables": tables,
    }
    path = safe_join(out_dir, "metadata.json")
    tmp = path.with_name(path.name + ".partial")
    tmp.write_text(json.dumps(doc, indent=2, ensure_ascii=False, allow_nan=False) + "\n")
    tmp.replace(path)
    return path
