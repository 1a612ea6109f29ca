"""Loading stored sessions into ``server.metrics.TrialData``, one trial at a time.

A trial of the analysis is a row of the session's ``trials`` table with outcome
``success`` or ``timeout`` in a ``free_space`` or ``force_field`` block (condition
"free" / "field"). Other rows are counted as excluded with the reason:
familiarisation trials, ``aborted`` / ``interrupted`` attempts (the runner re-runs
those trials as a new attempt, which is analysed).

The trial window runs from **target onset** (the task's ``target_shown`` event of
that block and trial inside the trial's stored interval, or, without the event, the
first ``state`` row of the interval with a finite ``target_rad``) to the trial's
stored end (the success or the timeout). The outcome is the task's (``success``,
``completion_s`` = end - onset, dwell included); near misses come from the
trajectory (``server.metrics``). The start position is the protocol's nominal
``task.start_deg``; the target width and in-target tolerance come from the stored
protocol's screen geometry (the circles intersect).

Nothing is held beyond one trial: 1440 trials of 1 kHz state would not fit in memory.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from server.metrics import TrialData, target_geometry_rad
from server.protocol import Protocol
from server.storage import DataRoot, SessionStore, Trial

from ._errors import AnalysisInputError

CONDITION_OF_KIND: dict[str, str] = {"free_space": "free", "force_field": "field"}
MEASURE_COLUMNS: tuple[str, ...] = (
    "q_f_rad",
    "dq_f_rad_s",
    "tau_f_nm",
    "tau_ext_nm",
    "q_r_rad",
    "k_nm_rad",
    "d_nm_s_rad",
)
ANALYSED_OUTCOMES = ("success", "timeout")


@dataclass(frozen=True, slots=True)
class TrialLabels:
    """What identifies and describes one analysed trial (angles in degrees for tables).

    ``onset_t_s`` / ``end_t_s`` are session times [s] of target onset and trial end;
    ``nm_task`` the near misses the task counted (None if not stored).
    """

    session_id: str
    participant: str
    population: str
    method: str
    condition: str
    block_index: int
    block_name: str
    trial_index: int
    attempt: int
    target: str
    target_deg: float
    start_deg: float
    outcome: str
    onset_t_s: float
    end_t_s: float
    onset_source: str
    nm_task: int | None


@dataclass(frozen=True, slots=True)
class ExcludedTrial:
    """A stored trial row the analysis does not use, and why."""

    session_id: str
    block_index: int
    trial_index: int
    attempt: int
    reason: str


@dataclass(frozen=True, slots=True)
class Geometry:
    """Task geometry of a protocol [rad] and times [s]."""

    start_rad: float
    target_width_rad: float
    in_target_tol_rad: float
    dwell_s: float
    timeout_s: float


@dataclass(frozen=True)
class SessionContext:
    """A session opened for analysis: its protocol, participant and the trials to analyse."""

    store: SessionStore
    protocol: Protocol
    participant: str
    population: str
    geometry: Geometry
    trials: tuple[TrialLabels, ...]
    excluded: tuple[ExcludedTrial, ...]

    @property
    def session_id(self) -> str:
        return self.store.session_id


def open_store(session: str | Path, data_dir: Path | str | None = None) -> SessionStore:
    """A session given as a folder (or its ``session.sqlite``) or as an id under ``data_dir``."""
    path = Path(session)
    if path.name == "session.sqlite" and path.is_file():
        path = path.parent
    if (path / "session.sqlite").is_file():
        return SessionStore.open(path)
    if data_dir is None:
        raise AnalysisInputError(f"session {session!s}: no session folder and no --data-dir given")
    root = DataRoot(data_dir, create=False)
    return root.open_session(str(session))


def population_of(store: SessionStore) -> str:
    """``able`` / ``amputee`` / ... of the participant, or ``unknown``.

    From the session metadata (``participant.population`` or ``participant.profile``),
    else from a virtual participant source's profile.
    """
    part = store.meta().get("participant")
    if isinstance(part, dict):
        for key in ("population", "profile"):
            if isinstance(part.get(key), str):
                return str(part[key])
    for src in reversed(store.sources()):
        s = src.settings if isinstance(src.settings, dict) else {}
        for sub in (s.get("settings"), s.get("source")):
            if isinstance(sub, dict) and isinstance(sub.get("profile"), str):
                return str(sub["profile"])
    return "unknown"


def protocol_of(store: SessionStore) -> Protocol:
    stored = store.protocol()
    if stored is None:
        raise AnalysisInputError(f"session {store.session_id}: no protocol stored")
    try:
        return Protocol.model_validate(stored)
    except ValidationError as exc:
        raise AnalysisInputError(
            f"session {store.session_id}: stored protocol is invalid ({exc.errors()[0]['msg']})"
        ) from None


def geometry_of(protocol: Protocol) -> Geometry:
    scr = protocol.screen
    dp_per_rad = scr.px_per_deg * 180.0 / math.pi / scr.px_per_dp
    width, tol = target_geometry_rad(scr.cursor_radius_dp, scr.target_radius_dp, dp_per_rad)
    return Geometry(
        start_rad=math.radians(protocol.task.start_deg),
        target_width_rad=width,
        in_target_tol_rad=tol,
        dwell_s=protocol.task.dwell_s,
        timeout_s=protocol.task.timeout_s,
    )


def _target_name(protocol: Protocol, target_rad: float | None) -> tuple[str, float]:
    if target_rad is None or not math.isfinite(target_rad):
        return "?", math.nan
    deg = math.degrees(target_rad)
    for t in protocol.targets:
        if abs(t.deg - deg) < 1e-6:
            return t.name, t.deg
    return f"{deg:.1f}deg", deg


def _onsets(store: SessionStore) -> dict[tuple[int, int], list[float]]:
    out: dict[tuple[int, int], list[float]] = {}
    for ev in store.events("target_shown"):
        if ev.block_index is None or ev.trial_index is None or ev.t_s is None:
            continue
        out.setdefault((ev.block_index, ev.trial_index), []).append(float(ev.t_s))
    return out


def _state_onset(store: SessionStore, t0: float, t1: float) -> float | None:
    t, cols = store.read_stream("state", t0, t1, columns=["target_rad"])
    shown = np.flatnonzero(np.isfinite(cols["target_rad"]))
    return float(t[shown[0]]) if shown.size else None


def _nm_task(trial: Trial) -> int | None:
    v = trial.measures.get("near_misses") if isinstance(trial.measures, dict) else None
    return int(v) if isinstance(v, int | float) and math.isfinite(v) else None


def session_context(store: SessionStore) -> SessionContext:
    """Open ``store`` for analysis: protocol, population and the trials to analyse."""
    protocol = protocol_of(store)
    geom = geometry_of(protocol)
    onsets = _onsets(store)
    sid = store.session_id
    labels: list[TrialLabels] = []
    excluded: list[ExcludedTrial] = []
    population = population_of(store)
    for tr in store.trials():
        attempt = int(tr.attempt or 0)

        def skip(reason: str, tr: Trial = tr, attempt: int = attempt) -> None:
            excluded.append(ExcludedTrial(sid, tr.block_index, tr.trial_index, attempt, reason))

        block = (
            protocol.blocks[tr.block_index] if 0 <= tr.block_index < len(protocol.blocks) else None
        )
        kind = tr.condition or (block.kind if block is not None else None)
        condition = CONDITION_OF_KIND.get(str(kind))
        method = tr.method or (block.method if block is not None else None)
        if tr.outcome not in ANALYSED_OUTCOMES:
            skip(f"outcome {tr.outcome}")
            continue
        if condition is None:
            skip(f"block kind {kind}")
            continue
        if method not in ("M", "B"):
            skip(f"method {method}")
            continue
        if tr.start_t_s is None or tr.end_t_s is None:
            skip("no start or end time stored")
            continue
        t0, t1 = float(tr.start_t_s), float(tr.end_t_s)
        cands = [t for t in onsets.get((tr.block_index, tr.trial_index), []) if t0 <= t <= t1]
        onset, source = (cands[-1], "target_shown event") if cands else (None, "")
        if onset is None:
            onset, source = _state_onset(store, t0, t1), "state target_rad"
        if onset is None:
            skip("no target onset (no target_shown event, no state row with a target)")
            continue
        target_rad = tr.target_rad
        name, deg = _target_name(protocol, target_rad)
        labels.append(
            TrialLabels(
                session_id=sid,
                participant=store.participant_code,
                population=population,
                method=str(method),
                condition=condition,
                block_index=tr.block_index,
                block_name=block.name if block is not None else "",
                trial_index=tr.trial_index,
                attempt=attempt,
                target=name,
                target_deg=deg,
                start_deg=protocol.task.start_deg,
                outcome=tr.outcome,
                onset_t_s=onset,
                end_t_s=t1,
                onset_source=source,
                nm_task=_nm_task(tr),
            )
        )
    return SessionContext(
        store, protocol, store.participant_code, population, geom, tuple(labels), tuple(excluded)
    )


def read_trial_columns(
    store: SessionStore, labels: TrialLabels, columns: Sequence[str]
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """State rows of the trial window [onset, end] as ``(t_s, {column: array})``."""
    names = [c for c in columns if c in store.streams["state"].names]
    return store.read_stream("state", labels.onset_t_s, labels.end_t_s, columns=names)


def trial_data(ctx: SessionContext, labels: TrialLabels) -> TrialData:
    """The ``TrialData`` of one trial (raises MetricsInputError for unusable samples)."""
    t, cols = read_trial_columns(ctx.store, labels, MEASURE_COLUMNS)
    return _trial_data_of(ctx, labels, t, cols)


def _trial_data_of(
    ctx: SessionContext, labels: TrialLabels, t: np.ndarray, cols: dict[str, np.ndarray]
) -> TrialData:
    """The ``TrialData`` of one trial from its window's state rows ``(t, cols)``."""
    g = ctx.geometry
    success = labels.outcome == "success"
    completion = labels.end_t_s - labels.onset_t_s if success else None
    if completion is not None:
        # The task's completion is end - onset on the 1 ms grid; clamp float noise of
        # the subtraction into the range TrialData accepts.
        completion = min(max(completion, g.dwell_s), g.timeout_s)
    return TrialData(
        t_s=t,
        **{c: cols[c] for c in MEASURE_COLUMNS},
        start_rad=g.start_rad,
        target_rad=math.radians(labels.target_deg),
        target_width_rad=g.target_width_rad,
        in_target_tol_rad=g.in_target_tol_rad,
        dwell_s=g.dwell_s,
        timeout_s=g.timeout_s,
        success=success,
        completion_s=completion,
    )


def iter_trial_data(ctx: SessionContext) -> Iterator[tuple[TrialLabels, TrialData | Exception]]:
    """Each analysed trial with its data, or the exception that made it unusable.

    One ``read_stream`` per trial window: storage finds the window's chunks through its
    index, so a trial costs its own chunks, not a pass over the session's.
    """
    for labels in ctx.trials:
        try:
            yield labels, trial_data(ctx, labels)
        except (ValueError, KeyError) as exc:
            yield labels, exc


def answers_of(ctx: SessionContext) -> list[dict[str, Any]]:
    """Questionnaire answers with the method and condition of their block."""
    out = []
    blocks = ctx.protocol.blocks
    for a in ctx.store.answers():
        block = blocks[a.block_index] if 0 <= a.block_index < len(blocks) else None
        out.append(
            {
                "session_id": ctx.session_id,
                "participant": ctx.participant,
                "questionnaire_id": a.questionnaire_id,
                "block_index": a.block_index,
                "method": None if block is None else block.method,
                "condition": None if block is None else CONDITION_OF_KIND.get(block.kind),
                "item_id": a.item_id,
                "value": a.value,
            }
        )
    return out
