"""Applying a command to the open session's runner.

The engine has checked the role, that the command names the open session and the
allowed-commands rule before it calls ``apply_command``; it opens and creates sessions
itself. Slow work (starting a source, preparing an activity) runs here on the caller's
thread without the live-state lock; each change of the live state takes it, for
microseconds (the loop thread ticks under the same lock).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from datetime import UTC, datetime
from typing import TYPE_CHECKING, assert_never

from server.runtime._act_questionnaire import DeclinedBy
from server.runtime._select import SourceContext, select_source
from server.runtime.commands import (
    Abort,
    AbortAndRepeat,
    Command,
    CreateSession,
    DeclineQuestionnaire,
    NextStep,
    OpenSession,
    Pause,
    Ready,
    RedoRepetition,
    Report,
    Resume,
    ScreenReport,
    SelectSource,
    SignalCheck,
    SkipQuestionnaire,
    StartAcquisition,
    StartBlock,
    StartCalibration,
    StartCommand,
    TaskShown,
    Train,
)

if TYPE_CHECKING:
    from server.runtime._runner import SessionRunner

__all__ = ["apply_command", "start_activity"]


def apply_command(
    runner: SessionRunner,
    cmd: Command,
    *,
    lock: threading.RLock,
    now: Callable[[], float],
    sources: SourceContext,
) -> str:
    """Run ``cmd`` on ``runner``; returns the message of its (successful) result.

    ``now()``: the session time a command runs at (s); ``sources``: what selecting a
    source needs. Raises ``CommandRefusedError``, ``ValueError`` or ``OSError`` when
    the command cannot run (the engine turns them into results)."""
    match cmd:
        case CreateSession() | OpenSession():
            raise TypeError(f"{cmd.type}: the engine swaps sessions itself")
        case SelectSource():
            t = select_source(sources, runner, cmd)
            runner.session_changed(t)
            return f"source {cmd.kind} connected"
        case SignalCheck() | StartCalibration() | StartAcquisition() | Train() | StartBlock():
            return start_activity(runner, cmd, lock=lock, now=now)
        case NextStep():
            return start_activity(runner, cmd, lock=lock, now=now)
        case Pause() | Resume() | Abort() | RedoRepetition() | Ready():
            with lock:
                runner.control(cmd.type, now())
            return cmd.type
        case DeclineQuestionnaire() | SkipQuestionnaire():
            by: DeclinedBy = "participant" if isinstance(cmd, DeclineQuestionnaire) else "clinician"
            at_utc = datetime.now(UTC).isoformat(timespec="microseconds")
            with lock:
                runner.questionnaire_declined(
                    now(), by=by, at_utc=at_utc, ref=cmd.questionnaire_id,
                    block_index=cmd.block_index, occasion=cmd.occasion, reason=cmd.reason,
                )  # fmt: skip
            outcome = "declined" if by == "participant" else "skipped"
            return f"questionnaire {outcome}"
        case TaskShown():
            with lock:
                runner.task_shown(now(), cmd.trial_index)
            return "task shown"
        case ScreenReport():
            with lock:
                runner.screen_reported(now(), cmd.model_dump(exclude={"type", "session_id"}))
            return "screen recorded"
        case AbortAndRepeat():
            with lock:
                runner.abort_and_repeat(now())
            return "trial aborted; it runs again"
        case Report():
            with lock:  # the analysis reads the store: every sample queued so far
                runner.session.flush_rows()
            runner.session.writer.flush()
            with lock:
                runner.start_report(now())
            return "report started"
        case _:
            assert_never(cmd)


def start_activity(
    runner: SessionRunner, cmd: StartCommand, *, lock: threading.RLock, now: Callable[[], float]
) -> str:
    """Prepare the activity of ``cmd`` (slow parts without the lock) and begin it."""
    with lock:  # a dataset read from the store must see every sample
        runner.session.flush_rows()
    activity = runner.prepare(cmd)  # slow parts, no lock
    with lock:
        runner.begin(activity, now())
    return f"{activity.phase} started"
