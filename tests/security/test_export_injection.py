"""CSV injection (issue 13 item 5): text cells that a spreadsheet would run as a formula
are neutralised in the CSV export (OWASP: a leading single quote); parquet and the
database keep the raw value; numeric columns stay numbers, negative ones included."""

from __future__ import annotations

import csv
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from server.storage import TABLES, Answer, BlockProgress, DataRoot, SessionStore, Trial
from server.storage.export import export_session

# Free-text answers as an attacker (or a careless participant) would type them.
PAYLOADS = (
    '=HYPERLINK("http://evil.example/?x="&A1,"click")',
    "+cmd|' /C calc'!A0",
    "-2+3+cmd|' /C calc'!A0",
    "@SUM(1+1)*cmd|' /C calc'!A0",
    "\t=1+1",
    "\r=1+1",
)
HARMLESS = ("plain answer", "a=b", "1-2", "'already quoted")
TRIGGERS = ("=", "+", "-", "@", "\t", "\r")


@pytest.fixture
def store(tmp_path: Path) -> SessionStore:
    root = DataRoot(tmp_path / "sessions")
    root.add_participant("P01")
    store = root.create_session("s01", "P01")
    values = PAYLOADS + HARMLESS
    with store.writer() as w:
        w.set_protocol({"name": "demo"})
        w.block_progress(BlockProgress(0, "started", 0.1, name="-block", method="M"))
        w.start_trial(0, 0, 0.2, payload={"method": "M"})
        # A negative target and a text column that starts with "-": only the text is quoted.
        w.end_trial(Trial(0, 0, "success", 0.2, 0.5, "M", condition="-ff", target_rad=-0.5))
        w.append_event("=cmd|' /C calc'!A0", -1.25, payload={"note": "=1+1"})
        w.append_answers(
            [
                Answer("post", 0, f"Q{i}", v, i, "2026-03-01T09:01:00+00:00", "2026-03-01T09:02Z")
                for i, v in enumerate(values)
            ]
        )
    return store


def _csv_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def test_csv_cells_that_would_run_as_formulas_are_quoted(store: SessionStore, tmp_path) -> None:
    out = tmp_path / "csv"
    files = export_session(store, "csv", out)
    # No text cell of any exported CSV file starts with a formula trigger; every cell
    # of a numeric column is a number (or empty for NULL).
    specs = {t.name: t for t in TABLES}
    for path in files:
        if path.suffix != ".csv":
            continue
        spec = specs.get(path.stem)
        text = {c.name for c in spec.columns if _is_text(c.sql)} if spec else set()
        for row in _csv_rows(path):
            for column, cell in row.items():
                if column in text:
                    assert not cell.startswith(TRIGGERS), (path.name, column, cell)
                else:
                    assert cell == "" or _numeric(cell), (path.name, column, cell)
    answers = {r["item_id"]: r["value"] for r in _csv_rows(out / "answers.csv")}
    for i, raw in enumerate(PAYLOADS):
        assert answers[f"Q{i}"] == "'" + raw
    for i, raw in enumerate(HARMLESS, start=len(PAYLOADS)):
        assert answers[f"Q{i}"] == raw  # nothing else is touched
    (trial,) = _csv_rows(out / "trials.csv")
    assert trial["condition"] == "'-ff"
    assert float(trial["target_rad"]) == -0.5  # a negative number is a number, not text
    assert {r["kind"] for r in _csv_rows(out / "events.csv")} >= {"'=cmd|' /C calc'!A0"}
    ev = next(r for r in _csv_rows(out / "events.csv") if r["kind"].startswith("'"))
    assert float(ev["t_s"]) == -1.25
    (block,) = [r for r in _csv_rows(out / "blocks.csv") if r["status"] == "started"]
    assert block["name"] == "'-block"


def _is_text(sql: str) -> bool:
    return sql.split()[0].upper() not in ("INTEGER", "REAL")


def _numeric(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def test_parquet_and_database_keep_the_raw_values(store: SessionStore, tmp_path) -> None:
    export_session(store, "parquet", tmp_path / "pq")
    table = pq.read_table(tmp_path / "pq" / "answers.parquet").to_pylist()
    values = PAYLOADS + HARMLESS
    assert [r["value"] for r in sorted(table, key=lambda r: r["shown_order"])] == list(values)
    assert [a.value for a in sorted(store.answers(), key=lambda a: a.shown_order)] == list(values)
    trials = pq.read_table(tmp_path / "pq" / "trials.parquet").to_pylist()
    assert trials[0]["condition"] == "-ff" and trials[0]["target_rad"] == -0.5
