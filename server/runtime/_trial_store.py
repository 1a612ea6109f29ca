"""What a segment of reaching trials stores: the block's progress, each trial's start
and its row with outcome and measures.

A storage failure does not stop the block: it is a ``storage`` fault (the clinician
sees it) and the trial goes on; what was stored before stays.
"""

from __future__ import annotations

from typing import Any

from server.runtime._session import LiveSession
from server.storage import BlockProgress, Trial
from server.task import TrialsStep

__all__ = ["store_block_progress", "store_trial_end", "store_trial_start"]


def store_block_progress(session: LiveSession, step: TrialsStep, status: str, t_s: float) -> None:
    """The block of ``step`` is ``status`` (started, resumed, completed, interrupted)."""
    try:
        session.writer.block_progress(
            BlockProgress(
                step.block_index,
                status,  # type: ignore[arg-type]
                t_s,
                name=step.block_name,
                method=step.method,
                condition=step.block_kind,
                n_trials=step.block_trials,
            )
        )
    except Exception as exc:
        session.faults.record("storage", t_s, f"block progress not stored: {exc}")


def store_trial_start(
    session: LiveSession, step: TrialsStep, trial_index: int, t_s: float, payload: dict[str, Any]
) -> None:
    """Trial ``trial_index`` of the block started at ``t_s`` (session time, s)."""
    try:
        session.writer.start_trial(step.block_index, trial_index, t_s, payload=payload)
    except Exception as exc:
        session.faults.record("storage", t_s, f"trial start not stored: {exc}")


def store_trial_end(
    session: LiveSession,
    step: TrialsStep,
    trial_index: int,
    outcome: str,
    *,
    start_t_s: float,
    end_t_s: float,
    target_rad: float,
    target_width_rad: float,
    measures: dict[str, Any],
) -> None:
    """The trial's row: ``outcome`` (success, timeout, aborted), its times (s), its
    target (rad) and ``measures`` (with the participant's screen it ran on)."""
    measures = {**measures, "screen": session.participant_screen}  # the window it ran in
    try:
        session.writer.end_trial(
            Trial(
                step.block_index,
                trial_index,
                outcome,
                start_t_s=start_t_s,
                end_t_s=end_t_s,
                method=step.method,
                condition=step.block_kind,
                target_rad=target_rad,
                target_width_rad=target_width_rad,
                measures=measures,
            )
        )
    except Exception as exc:
        session.faults.record("storage", end_t_s, f"trial end not stored: {exc}")
