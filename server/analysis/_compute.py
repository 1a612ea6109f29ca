"""Per-trial measures of whole sessions, as tasks on Dask.

``compute_session(folder, config)`` opens one session, streams its trials through
``server.metrics.trial_measures`` and returns a picklable :class:`SessionResult`.
``compute_sessions`` runs it for many sessions as tasks (``server.cluster``): on the
caller's Dask client (the in-silico study's, a real cluster's: its workers must see
the session folders at the same paths), else on an embedded cluster of
``config.workers`` processes, else (one worker or one session) in this process.

MI / CMI stride: the state is stored at 1 kHz, but q_r only changes with the 25 Hz
features and the KSG estimators assume independent samples, so every sample adds
cost and serial dependence rather than information. ``mi_stride = 10`` (100 Hz)
keeps 1440 trials at well under a second each and is stated in every report;
compare values computed with the same stride only (docs/metrics.md).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from server.cluster import Report, open_client, run_tasks
from server.metrics import MeasureUndefinedWarning, TrialMeasures, trial_measures

from ._errors import AnalysisInputError
from ._load import (
    ExcludedTrial,
    Geometry,
    SessionContext,
    TrialLabels,
    answers_of,
    iter_trial_data,
    session_context,
)
from ._load import open_store as _open_store

DEFAULT_MI_STRIDE = 10


@dataclass(frozen=True, slots=True)
class AnalysisConfig:
    """Options of the analysis.

    k: neighbours of the KSG estimators; mi_stride: MI / CMI on every n-th 1 kHz sample;
    seed: the estimators' tie-breaking jitter; workers: processes; statistic: the
    per-participant value the tests compare ("mean" or "median" of the trials);
    untested_populations: participants of these populations are reported but left out
    of the M-vs-B tests (the paper tested its 8 able-bodied participants and reported
    the amputee separately).
    """

    k: int = 3
    mi_stride: int = DEFAULT_MI_STRIDE
    seed: int = 0
    workers: int = 2
    statistic: Literal["mean", "median"] = "mean"
    untested_populations: tuple[str, ...] = ("amputee",)

    def __post_init__(self) -> None:
        if self.k < 1:
            raise AnalysisInputError(f"k: must be >= 1, got {self.k}")
        if self.mi_stride < 1:
            raise AnalysisInputError(f"mi_stride: must be >= 1, got {self.mi_stride}")
        if self.workers < 1:
            raise AnalysisInputError(f"workers: must be >= 1, got {self.workers}")
        if self.statistic not in ("mean", "median"):
            raise AnalysisInputError(f"statistic: 'mean' or 'median', got {self.statistic!r}")


@dataclass(frozen=True, slots=True)
class TrialRow:
    """One analysed trial: labels, measures, q_f at onset [deg] and measure warnings."""

    labels: TrialLabels
    measures: TrialMeasures
    q_f_onset_deg: float
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class SessionResult:
    """Everything the report needs from one session (picklable)."""

    session_id: str
    folder: str
    participant: str
    population: str
    protocol_name: str
    rows: tuple[TrialRow, ...]
    excluded: tuple[ExcludedTrial, ...]
    answers: tuple[dict[str, Any], ...]
    choice_options: dict[str, tuple[tuple[str, str], ...]]
    geometry: Geometry
    compute_s: float


def _choice_options(ctx: Any) -> dict[str, tuple[tuple[str, str], ...]]:
    """``{item_id: ((option_id, label), ...)}`` of the protocol's choice items."""
    out: dict[str, tuple[tuple[str, str], ...]] = {}
    for q in ctx.protocol.questionnaires.values():
        for item in q.items:
            if item.kind == "choice" and item.id not in out:
                out[item.id] = tuple((o.id, o.label) for o in item.options)
    return out


def _measure_trials(
    ctx: SessionContext, config: AnalysisConfig
) -> tuple[list[TrialRow], list[ExcludedTrial]]:
    """Measures of every analysed trial of ``ctx`` and the trials excluded."""
    rows: list[TrialRow] = []
    excluded = list(ctx.excluded)
    for labels, data in iter_trial_data(ctx):
        key = (ctx.session_id, labels.block_index, labels.trial_index, labels.attempt)
        if isinstance(data, Exception):
            excluded.append(ExcludedTrial(*key, f"unusable samples: {data}"))
            continue
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", MeasureUndefinedWarning)
            try:
                m = trial_measures(data, k=config.k, mi_stride=config.mi_stride, seed=config.seed)
            except ValueError as exc:
                excluded.append(ExcludedTrial(*key, f"measures undefined: {exc}"))
                continue
        notes = tuple(sorted({str(w.message) for w in caught if issubclass(w.category, Warning)}))
        rows.append(TrialRow(labels, m, math.degrees(float(data.q_f_rad[0])), notes))
    return rows, excluded


def compute_session(
    folder: str | Path, config: AnalysisConfig, *, session_report: bool = False
) -> SessionResult:
    """Measures of every analysed trial of the session in ``folder``; with
    ``session_report`` also the session's own ``report.html`` in its folder (rendered
    here, so the reports of many sessions are drawn in parallel too)."""
    t0 = time.perf_counter()
    store = _open_store(folder)
    ctx = session_context(store)
    rows, excluded = _measure_trials(ctx, config)
    result = SessionResult(
        session_id=ctx.session_id,
        folder=str(store.folder),
        participant=ctx.participant,
        population=ctx.population,
        protocol_name=ctx.protocol.name,
        rows=tuple(rows),
        excluded=tuple(excluded),
        answers=tuple(answers_of(ctx)),
        choice_options=_choice_options(ctx),
        geometry=ctx.geometry,
        compute_s=time.perf_counter() - t0,
    )
    if session_report:
        from ._pipeline import REPORT_NAME, write_report  # (a cycle at import time)

        write_report([result], config, store.folder / REPORT_NAME, f"Session {result.session_id}")
    return result


def measure_task(
    folder: str, config: AnalysisConfig, session_report: bool, report: Report
) -> SessionResult:
    """``compute_session`` as a ``server.cluster`` task (the study measures each
    participant's session with it as soon as the participant finished)."""
    return compute_session(folder, config, session_report=session_report)


def session_key(folder: str | Path) -> str:
    """The key of a session folder in ``measured`` mappings (its resolved path)."""
    return str(Path(folder).resolve())


def compute_sessions(
    folders: Sequence[str | Path],
    config: AnalysisConfig,
    progress: Callable[[int, int, SessionResult], None] | None = None,
    *,
    session_reports: bool = False,
    client: Any = None,
    measured: Mapping[str, SessionResult] | None = None,
) -> list[SessionResult]:
    """``compute_session`` for each folder, in input order: tasks on ``client`` (a
    ``distributed.Client``), else on ``config.workers`` embedded worker processes, else
    here. ``progress(i, n, result)`` as each finishes. A session that fails raises
    ``server.cluster.TasksFailedError`` naming it, after the others are measured.

    ``measured``: results already computed with the same ``config`` (and, if
    ``session_reports``, the session's report written), by :func:`session_key`; those
    sessions are not measured again."""
    folders = [str(f) for f in folders]
    results: dict[int, SessionResult] = {}
    n = len(folders)

    def done(i: int, res: SessionResult) -> None:
        results[i] = res
        if progress is not None:
            progress(len(results), n, res)

    known = dict(measured or {})
    todo: list[int] = []
    for i, f in enumerate(folders):
        if session_key(f) in known:
            done(i, known[session_key(f)])
        else:
            todo.append(i)
    if not todo:
        return [results[i] for i in range(n)]
    if client is None and (config.workers == 1 or len(todo) == 1):
        for i in todo:
            done(i, compute_session(folders[i], config, session_report=session_reports))
        return [results[i] for i in range(n)]
    tasks = [(f"session-{i}", (folders[i], config, session_reports)) for i in todo]

    def on_result(name: str, res: SessionResult) -> None:
        done(int(name.rsplit("-", 1)[1]), res)

    if client is not None:
        run_tasks(client, measure_task, tasks, lambda _m: None, on_result=on_result)
    else:
        with open_client(workers=min(config.workers, len(todo))) as own:
            run_tasks(own, measure_task, tasks, lambda _m: None, on_result=on_result)
    return [results[i] for i in range(n)]
