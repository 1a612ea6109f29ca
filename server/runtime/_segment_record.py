"""What a segment of reaching trials leaves in the record: the block's progress, its
start and end events, each trial's start and its row with outcome and measures, and
the live trial_start / trial_end messages (published, not stored: the trials row and
storage's trial events are the record).

A storage failure does not stop the block: it is a ``storage`` fault (the clinician
sees it) and the trial goes on; what was stored before stays.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from server.runtime._session import LiveSession
from server.storage import BlockProgress, Trial
from server.task import TaskEvent, TrialsStep

__all__ = [
    "describe_block",
    "publish_trial_end",
    "publish_trial_start",
    "record_segment_end",
    "record_segment_start",
    "store_block_progress",
    "store_trial_end",
    "store_trial_start",
]


def describe_block(step: TrialsStep) -> dict[str, Any]:
    """The block's name, condition and method (in every block and segment event)."""
    return {"block_name": step.block_name, "block_kind": step.block_kind, "method": step.method}


def record_segment_start(
    session: LiveSession,
    step: TrialsStep,
    t_s: float,
    *,
    pos: int,
    resumed: bool,
    normalizer: dict[str, Any],
) -> None:
    """The segment starts at ``t_s`` with its ``pos``-th trial (a resumed block, a new
    one, or the block's next segment); ``normalizer``: which normaliser its features
    use, with its maxima."""
    if resumed:
        store_block_progress(session, step, "resumed", t_s)
    elif step.first_of_block and pos == 0:
        store_block_progress(session, step, "started", t_s)
        session.emit("block_start", t_s, describe_block(step), block_index=step.block_index)
    session.emit(
        "block_segment_start",
        t_s,
        {
            **describe_block(step),
            "first_trial": step.first_trial + pos,
            "trials": len(step.target_indices) - pos,
            "normalizer": normalizer,
        },
        block_index=step.block_index,
    )


def record_segment_end(
    session: LiveSession, step: TrialsStep, t_s: float, results: Sequence[dict[str, Any]]
) -> None:
    """The segment's trials are done (``results``: one per trial); the last segment of
    the block completes the block."""
    if step.first_trial + len(step.target_indices) >= step.block_trials:
        store_block_progress(session, step, "completed", t_s)
        session.emit("block_end", t_s, describe_block(step), block_index=step.block_index)
    n_ok = sum(r["outcome"] == "success" for r in results)
    session.emit(
        "block_segment_end",
        t_s,
        {
            **describe_block(step),
            "successes": n_ok,
            "trials": len(results),
            "result": {
                k: v
                for k, v in session.results.get(f"block-{step.block_index}", {}).items()
                if k != "title"
            },
        },
        block_index=step.block_index,
    )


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


def publish_trial_start(
    session: LiveSession,
    step: TrialsStep,
    trial_index: int,
    t_s: float,
    events: Sequence[TaskEvent],
    payload: dict[str, Any],
) -> None:
    """Publish the task's TrialStart ``events`` with the trial's ``payload`` (already
    stored by ``store_trial_start`` as storage's trial_start event)."""
    for ev in events:
        rec = ev.to_record()
        rec.pop("kind"), rec.pop("t_s")
        session.emit(
            "trial_start",
            t_s,
            {**rec, **payload, "trials_in_block": step.block_trials},
            block_index=step.block_index,
            trial_index=trial_index,
            store=False,
        )


def publish_trial_end(
    session: LiveSession, step: TrialsStep, trial_index: int, t_s: float, result: dict[str, Any]
) -> None:
    """Count the finished trial in the block's results so far and publish ``result``
    (outcome, target, measures) with them as ``block_so_far``; adds that key to ``result``."""
    result["block_so_far"] = session.trial_finished(
        step.block_index,
        trial_index,
        result["outcome"],
        result.get("elapsed_s"),
        result.get("near_misses"),
        title=f"Block {step.block_index + 1} · {step.block_name}",
        n_trials=step.block_trials,
    )
    session.emit(
        "trial_end",
        t_s,
        {**result, "trials_in_block": step.block_trials},
        block_index=step.block_index,
        trial_index=trial_index,
        store=False,  # the trials row and its trial_end event are the record
    )
