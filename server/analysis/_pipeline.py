"""The analysis pipeline: sessions -> trial measures -> tables, tests and the report.

``analyze`` writes into ``out_dir``: ``trials.csv``, ``summary.csv`` and
``report.html`` (all sessions together), and, unless told not to, each session's own
``report.html`` (that session alone) into its session folder, where the dashboard's
``/sessions/{id}/report`` serves it (drawn by the worker that measured the session).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ._aggregate import StudySummary, aggregate
from ._compute import AnalysisConfig, SessionResult, compute_sessions
from ._errors import AnalysisInputError
from ._load import open_store
from ._report import render_report
from ._tables import write_summary_csv, write_trials_csv

REPORT_NAME = "report.html"


@dataclass(frozen=True)
class AnalysisOutput:
    """Files written and the results behind them."""

    trials_csv: Path
    summary_csv: Path
    report_html: Path
    session_reports: tuple[Path, ...]
    results: tuple[SessionResult, ...]
    study: StudySummary


def resolve_sessions(
    sessions: Sequence[str | Path], data_dir: Path | str | None = None
) -> list[Path]:
    """Session folders of ``sessions`` (folders, ``session.sqlite`` files or ids under
    ``data_dir``), duplicates removed, in the given order."""
    if not sessions:
        raise AnalysisInputError("no session given")
    out: list[Path] = []
    for s in sessions:
        folder = open_store(s, data_dir).folder.resolve()
        if folder not in out:
            out.append(folder)
    return out


def write_report(
    results: Sequence[SessionResult], config: AnalysisConfig, path: Path, title: str
) -> tuple[Path, StudySummary]:
    study = aggregate(results, config)
    Path(path).write_text(render_report(results, study, config, title), encoding="utf-8")
    return Path(path), study


def analyze(
    sessions: Sequence[str | Path],
    out_dir: Path | str,
    *,
    data_dir: Path | str | None = None,
    config: AnalysisConfig | None = None,
    session_reports: bool = True,
    title: str = "impedance-lab analysis",
    progress: Callable[[str], None] | None = None,
    client: Any = None,
    measured: Mapping[str, SessionResult] | None = None,
) -> AnalysisOutput:
    """Analyse ``sessions`` and write the tables and reports (see the module docstring);
    ``client``: a ``distributed.Client`` to measure the sessions on; ``measured``:
    sessions measured already, with ``config`` and their reports as ``session_reports``
    asks (``compute_sessions``)."""
    cfg = config or AnalysisConfig()
    say = progress or (lambda _msg: None)
    folders = resolve_sessions(sessions, data_dir)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    def done(i: int, n: int, res: SessionResult) -> None:
        say(
            f"measures {i}/{n}: session {res.session_id} ({res.participant}): "
            f"{len(res.rows)} trials in {res.compute_s:.1f} s"
        )

    results = compute_sessions(
        folders, cfg, done, session_reports=session_reports, client=client, measured=measured
    )
    trials_csv = write_trials_csv([r for res in results for r in res.rows], out / "trials.csv")
    report, study = write_report(results, cfg, out / REPORT_NAME, title)
    summary_csv = write_summary_csv(study, out / "summary.csv")
    say(f"wrote {trials_csv}, {summary_csv}, {report}")
    per_session = [Path(r.folder) / REPORT_NAME for r in results] if session_reports else []
    if per_session:
        say(f"wrote the report of each session into its folder ({len(per_session)})")
    return AnalysisOutput(
        trials_csv, summary_csv, report, tuple(per_session), tuple(results), study
    )
