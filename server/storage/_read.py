"""Reading chunked streams and relational tables back, whole or streamed."""

from __future__ import annotations

import math
import sqlite3
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from server.storage._errors import StorageSchemaError
from server.storage._schema import StreamSchema
from server.storage._tables import CHUNK_SPAN_SQL

Columns = dict[str, np.ndarray]


_CHUNK = "n_rows, t0_s, t1_s, t_blob, data_blob"
# How much further back than the largest span an overlapping chunk may start, relative
# to the times involved: far above float64 rounding (~1e-16) in ``t0 - span`` and in the
# stored span, far below a sample period; a wider bound only reads an extra chunk.
_SPAN_MARGIN = 1e-9


def _overlapping_seqs(
    conn: sqlite3.Connection, stream: str, t0: float | None, t1: float | None
) -> list[int]:
    """``seq`` of every chunk that may hold a sample in [t0, t1], ascending.

    A chunk overlaps when ``t1_s >= t0`` and ``t0_s <= t1`` (its min and max time, so
    this holds for unordered timestamps too). Both are one-sided, which no index
    serves alone; but a chunk with ``t1_s >= t0`` starts at ``t0_s >= t0 - span``,
    the stream's largest ``t1_s - t0_s``. So the query is a range on the ``t0_s``
    index, ``[t0 - span, t1]``, with ``t1_s`` checked on those rows only (the ``+``
    keeps SQLite from choosing the ``t1_s`` index instead). The span is a scalar
    subquery of the same statement, so it sees the same snapshot as the range; with the
    span index it is one lookup, without it (a session from before the index, opened
    read-only) one pass over the chunk rows, not their blobs. A missing bound is
    -inf / +inf; NaN bounds (NULL in SQL) select nothing, as before.
    """
    lo = -math.inf if t0 is None else float(t0)
    hi = math.inf if t1 is None else float(t1)
    return sorted(r[0] for r in conn.execute(overlap_sql(stream), (lo, hi)))


def overlap_sql(stream: str) -> str:
    """The selection of :func:`_overlapping_seqs`; parameters ``?1`` = t0, ``?2`` = t1 [s]."""
    span = f"(SELECT MAX({CHUNK_SPAN_SQL}) FROM {stream})"
    # t0 - span - (|t0| + span) * margin, with the span written once: each subquery is
    # evaluated on its own, and without the span index each is a pass over the rows.
    lower = f"?1 - abs(?1) * {_SPAN_MARGIN!r} - {span} * {1 + _SPAN_MARGIN!r}"
    return f"SELECT seq FROM {stream} WHERE t0_s BETWEEN {lower} AND ?2 AND +t1_s >= ?1"


def _runs(seqs: list[int]) -> Iterator[tuple[int, int]]:
    """Consecutive runs ``(first, last)`` of the ascending ``seqs``."""
    i = 0
    while i < len(seqs):
        j = i
        while j + 1 < len(seqs) and seqs[j + 1] == seqs[j] + 1:
            j += 1
        yield seqs[i], seqs[j]
        i = j + 1


def _select_chunks(
    conn: sqlite3.Connection, stream: str, t0: float | None, t1: float | None
) -> Iterator[tuple[int, float, float, bytes, bytes]]:
    """``(n_rows, t0_s, t1_s, t_blob, data_blob)`` of the chunks that may overlap [t0, t1], in
    commit (``seq``) order: all of them without bounds, else only the overlapping ones.

    The selected chunks are fetched as runs of consecutive ``seq`` (one run for a stream
    whose times never decrease), each a rowid range read in order: no sort of blobs, and
    about one chunk in memory at a time. Chunks are never changed once committed, so
    fetching them after the selection gives the same bytes.
    """
    if t0 is None and t1 is None:
        yield from conn.execute(f"SELECT {_CHUNK} FROM {stream} ORDER BY seq")
        return
    sql = f"SELECT {_CHUNK} FROM {stream} WHERE seq BETWEEN ? AND ? ORDER BY seq"
    for first, last in _runs(_overlapping_seqs(conn, stream, t0, t1)):
        yield from conn.execute(sql, (first, last))


def _column_index(schema: StreamSchema, columns: Sequence[str] | None) -> tuple[list[str], Any]:
    names = list(schema.names)
    if columns is None:
        return names, slice(None)
    unknown = [c for c in columns if c not in names]
    if unknown:
        raise StorageSchemaError(
            f"stream {schema.name!r} has no column(s) {unknown}; it has {names}"
        )
    return list(columns), [names.index(c) for c in columns]


def iter_chunks(
    conn: sqlite3.Connection,
    schema: StreamSchema,
    *,
    t0: float | None = None,
    t1: float | None = None,
    columns: Sequence[str] | None = None,
) -> Iterator[tuple[np.ndarray, np.ndarray, list[str]]]:
    """Yield ``(t_s (n,), values (k, n), names)`` per stored chunk, masked to [t0, t1]."""
    names, idx = _column_index(schema, columns)
    n_cols = len(schema.names)
    lo = -math.inf if t0 is None else t0
    hi = math.inf if t1 is None else t1
    for n_rows, c_t0, c_t1, t_blob, data_blob in _select_chunks(conn, schema.name, t0, t1):
        t = np.frombuffer(t_blob, dtype="<f8")
        data = np.frombuffer(data_blob, dtype="<f8").reshape(n_cols, n_rows)[idx]
        # A chunk whose min and max lie in [t0, t1] is kept whole: no mask to build.
        if (t0 is not None or t1 is not None) and not (c_t0 >= lo and c_t1 <= hi):
            mask = np.ones(n_rows, dtype=bool)
            if t0 is not None:
                mask &= t >= t0
            if t1 is not None:
                mask &= t <= t1
            if not mask.all():
                t, data = t[mask], data[:, mask]
        if t.shape[0]:
            yield t, data, names


def iter_stream(
    conn: sqlite3.Connection,
    schema: StreamSchema,
    chunk_rows: int,
    *,
    t0: float | None = None,
    t1: float | None = None,
    columns: Sequence[str] | None = None,
) -> Iterator[tuple[np.ndarray, Columns]]:
    """Yield ``(t_s, {column: array})`` batches of at most ``chunk_rows`` rows, in order.

    Only about one batch plus one stored chunk is held in memory at a time.
    """
    if chunk_rows < 1:
        raise ValueError(f"chunk_rows must be >= 1, got {chunk_rows}")
    names = list(columns) if columns is not None else list(schema.names)
    pend_t: list[np.ndarray] = []
    pend_v: list[np.ndarray] = []
    pending = 0

    def emit(take: int) -> tuple[np.ndarray, Columns]:
        nonlocal pend_t, pend_v, pending
        t = np.concatenate(pend_t)
        v = np.concatenate(pend_v, axis=1)
        out_t, out_v = t[:take].copy(), v[:, :take]
        pend_t, pend_v = ([t[take:]], [v[:, take:]]) if take < t.shape[0] else ([], [])
        pending = t.shape[0] - take
        return out_t, {n: np.ascontiguousarray(out_v[i]) for i, n in enumerate(names)}

    for t, data, _ in iter_chunks(conn, schema, t0=t0, t1=t1, columns=columns):
        pend_t.append(t)
        pend_v.append(data)
        pending += t.shape[0]
        while pending >= chunk_rows:
            yield emit(chunk_rows)
    if pending:
        yield emit(pending)


def read_stream(
    conn: sqlite3.Connection,
    schema: StreamSchema,
    *,
    t0: float | None = None,
    t1: float | None = None,
    columns: Sequence[str] | None = None,
) -> tuple[np.ndarray, Columns]:
    """All samples in [t0, t1] as ``(t_s (n,), {column: (n,)})`` (float64 copies)."""
    ts: list[np.ndarray] = []
    vs: list[np.ndarray] = []
    names, _ = _column_index(schema, columns)
    for t, data, _ in iter_chunks(conn, schema, t0=t0, t1=t1, columns=columns):
        ts.append(t)
        vs.append(data)
    if not ts:
        return np.empty(0), {n: np.empty(0) for n in names}
    t_all = np.concatenate(ts)
    v_all = np.concatenate(vs, axis=1)
    return t_all, {n: np.ascontiguousarray(v_all[i]) for i, n in enumerate(names)}


def iter_rows(
    conn: sqlite3.Connection, table: str, columns: Sequence[str], batch_rows: int = 10_000
) -> Iterator[list[tuple[Any, ...]]]:
    """Yield lists of up to ``batch_rows`` rows of a relational table in id/key order."""
    order = "id" if "id" in columns else columns[0]
    cur = conn.execute(f"SELECT {', '.join(columns)} FROM {table} ORDER BY {order}")
    while rows := cur.fetchmany(batch_rows):
        yield rows
