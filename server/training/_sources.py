"""Reading the raw content of a training dataset: a session folder or an export folder.

Both give the same ``RawRecording`` (the dataset contract, docs/training.md):
streams ``emg`` (``ch1`` .. ``chN``) and ``angle`` (``q_fe_rad``), the events
(``rep_start`` / ``rep_end`` / ``redo`` / ``rep_aborted``) and the meta keys. An
export folder is what ``impedance-lab export --format csv|parquet`` writes: one file
per stream and table plus ``metadata.json``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ._errors import DatasetError

SESSION_DB = "session.sqlite"
EVENT_KINDS = ("rep_start", "rep_end", "redo", "rep_aborted")


@dataclass(frozen=True, slots=True)
class RawEvent:
    t_s: float
    kind: str
    payload: dict[str, Any]


@dataclass(frozen=True, slots=True)
class RawRecording:
    """Streams as ``(t_s (n,), {column: (n,)})``; events in commit order; meta as stored;
    the session's resolved protocol (parsed JSON) if it records one (a session does, and
    an export carries it in its ``protocol`` table)."""

    path: Path
    source: str  # "session" | "csv" | "parquet"
    streams: dict[str, tuple[np.ndarray, dict[str, np.ndarray]]]
    events: tuple[RawEvent, ...]
    meta: dict[str, Any]
    protocol: dict[str, Any] | None = None


def detect_source(path: Path) -> str:
    """ "session", "parquet" or "csv" from the folder's content; DatasetError otherwise."""
    if not path.exists():
        raise DatasetError(f"{path}: no such dataset folder")
    if path.is_file() and path.name == SESSION_DB:
        return "session"
    if not path.is_dir():
        raise DatasetError(f"{path}: a dataset is a session folder or an export folder")
    if (path / SESSION_DB).is_file():
        return "session"
    for fmt in ("parquet", "csv"):
        if (path / f"emg.{fmt}").is_file() or (path / f"events.{fmt}").is_file():
            return fmt
    raise DatasetError(
        f"{path}: neither a session folder ({SESSION_DB}) nor an export folder "
        "(emg.csv/emg.parquet, events, metadata.json)"
    )


def read_recording(path: str | Path) -> RawRecording:
    """Read the ``emg`` and ``angle`` streams (the ``cue`` stream only when there is no
    ``angle`` stream: the runtime's acquisition stores the measured angle there), the
    acquisition events and the meta."""
    path = Path(path)
    source = detect_source(path)
    if source == "session":
        folder = path.parent if path.name == SESSION_DB else path
        rec = _read_session(folder, ("emg", "angle"))
        if "angle" not in rec.streams:
            extra = _read_session(folder, ("cue",)).streams
            rec = replace(rec, streams={**rec.streams, **extra})
        return rec
    rec = _read_export(path, source, ("emg", "angle"))
    if "angle" not in rec.streams:
        extra = _read_export(path, source, ("cue",)).streams
        rec = replace(rec, streams={**rec.streams, **extra})
    return rec


def _read_session(folder: Path, names: tuple[str, ...]) -> RawRecording:
    from server.storage import SessionStore, StorageSchemaError

    try:
        store = SessionStore.open(folder)
    except (OSError, StorageSchemaError) as exc:
        raise DatasetError(f"{folder}: cannot open the session ({exc})") from None
    streams = {n: store.read_stream(n) for n in names if n in store.streams}
    events = tuple(
        RawEvent(float(e.t_s), e.kind, dict(e.payload or {}))
        for e in store.events()
        if e.kind in EVENT_KINDS and e.t_s is not None
    )
    protocol = store.protocol()
    return RawRecording(
        folder,
        "session",
        streams,
        events,
        store.meta(),
        protocol if isinstance(protocol, dict) else None,
    )


def _read_table(path: Path, fmt: str) -> dict[str, np.ndarray]:
    """Columns of one exported file (``{name: array}``); numeric columns as float64."""
    try:
        if fmt == "parquet":
            import pyarrow.parquet as pq

            table = pq.read_table(path)
        else:
            import pyarrow.csv as pacsv

            table = pacsv.read_csv(path)
    except Exception as exc:  # pyarrow raises its own error types for a bad file
        raise DatasetError(f"{path}: cannot read ({exc})") from None
    out: dict[str, np.ndarray] = {}
    for name in table.column_names:
        col = table.column(name)
        if col.type.id in _NUMERIC_TYPE_IDS:
            out[name] = col.to_numpy(zero_copy_only=False).astype(np.float64)
        else:
            out[name] = np.asarray(col.to_pylist(), dtype=object)
    return out


def _numeric_type_ids() -> frozenset[int]:
    import pyarrow as pa

    return frozenset(
        t.id for t in (pa.float64(), pa.float32(), pa.int64(), pa.int32(), pa.int8(), pa.null())
    )


_NUMERIC_TYPE_IDS = _numeric_type_ids()


def _read_export(folder: Path, fmt: str, names: tuple[str, ...]) -> RawRecording:
    streams: dict[str, tuple[np.ndarray, dict[str, np.ndarray]]] = {}
    for name in names:
        f = folder / f"{name}.{fmt}"
        if not f.is_file():
            continue
        cols = _read_table(f, fmt)
        if "t_s" not in cols:
            raise DatasetError(f"{f}: no t_s column")
        t = cols.pop("t_s")
        streams[name] = (t, cols)
    events: list[RawEvent] = []
    ef = folder / f"events.{fmt}"
    if ef.is_file():
        cols = _read_table(ef, fmt)
        for col in ("kind", "t_s", "payload_json"):
            if col not in cols:
                raise DatasetError(f"{ef}: missing column {col!r}")
        order = np.argsort(cols["id"], kind="stable") if "id" in cols else range(len(cols["kind"]))
        for i in order:
            kind, t = str(cols["kind"][i]), cols["t_s"][i]
            if kind not in EVENT_KINDS or t is None or not np.isfinite(float(t)):
                continue
            events.append(RawEvent(float(t), kind, _json(cols["payload_json"][i], ef)))
    meta = _export_meta(folder, fmt)
    return RawRecording(folder, fmt, streams, tuple(events), meta, _export_protocol(folder, fmt))


def _export_protocol(folder: Path, fmt: str) -> dict[str, Any] | None:
    """The session's resolved protocol from the exported ``protocol`` table (the row with
    the highest id wins, as in the session), or None for an export without it (exports made
    before the table was exported, or hand-made datasets: those train on the default map)."""
    f = folder / f"protocol.{fmt}"
    if not f.is_file():
        return None
    cols = _read_table(f, fmt)
    texts = cols.get("protocol_json")
    if texts is None or len(texts) == 0:
        return None
    last = int(np.argmax(cols["id"])) if "id" in cols else len(texts) - 1
    protocol = _json(texts[last], f)
    return protocol or None


def _json(text: Any, where: Path) -> dict[str, Any]:
    if text is None or (isinstance(text, float) and not np.isfinite(text)):
        return {}
    try:
        value = json.loads(str(text))
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{where}: malformed payload_json ({exc.msg})") from None
    return value if isinstance(value, dict) else {}


def _export_meta(folder: Path, fmt: str) -> dict[str, Any]:
    md = folder / "metadata.json"
    if md.is_file():
        try:
            doc = json.loads(md.read_text())
        except json.JSONDecodeError as exc:
            raise DatasetError(f"{md}: not JSON ({exc.msg} at line {exc.lineno})") from None
        if isinstance(doc, dict) and isinstance(doc.get("meta"), dict):
            return doc["meta"]
    mf = folder / f"meta.{fmt}"
    if mf.is_file():
        cols = _read_table(mf, fmt)
        if "key" in cols and "value_json" in cols:
            return {
                str(k): json.loads(str(v))
                for k, v in zip(cols["key"], cols["value_json"], strict=True)
            }
    return {}
