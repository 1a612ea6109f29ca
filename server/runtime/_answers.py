"""Questionnaire answers that storage could not take: bounded waits, kept in memory, told.

A submission is committed by the session's writer; the caller waits for that commit,
but never longer than ``timeout_s``. If the write fails (disk full, I/O error, the
writer stopped) or does not confirm in time:

- the answers are kept in memory (``UnstoredAnswers``, by form) until a later
  submission of the same form is stored, or refused (already stored, form closed);
- the clinician is told plainly: a ``storage`` fault in the event log naming the form
  and the cause, and what to do;
- the running activity is paused where it can be (a block); a waiting questionnaire
  stays open, so the protocol does not go on without the record;
- the caller gets ``AnswersNotStoredError``, never a hang.

``store_submission`` is that path for one submission (``Engine.store_answers``).
"""

from __future__ import annotations

import sqlite3
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from typing import TYPE_CHECKING, Any

from server.runtime._activity import CommandRefusedError, QuestionnaireClosedError
from server.storage import Answer, DataRoot, DuplicateAnswerError, StorageWriterError

if TYPE_CHECKING:
    from server.runtime._faults import FaultLog
    from server.runtime._runner import SessionRunner

FormKey = tuple[str, str, int, int]  # session, questionnaire, block, occasion


class AnswersNotStoredError(OSError):
    """Storage failed or did not confirm in time; the answers are kept in memory.
    The message is for the clinician (it names the form and the cause)."""


def form_key(session_id: str, answers: Sequence[Answer]) -> FormKey:
    a = answers[0]
    return (session_id, a.questionnaire_id, a.block_index, a.occasion)


def failed(exc: BaseException) -> Future[int]:
    """A future that already failed with ``exc`` (a writer that refuses at submit)."""
    fut: Future[int] = Future()
    fut.set_exception(exc)
    return fut


def wait_stored(fut: Future[Any], timeout_s: float, what: str) -> int:
    """The number stored once ``fut`` resolves; DuplicateAnswerError as itself; any
    storage failure or a wait over ``timeout_s`` as AnswersNotStoredError."""
    try:
        return int(fut.result(timeout=timeout_s))
    except DuplicateAnswerError:
        raise
    except FutureTimeout:
        raise AnswersNotStoredError(
            f"{what}: storage did not confirm within {timeout_s:g} s"
        ) from None
    except (StorageWriterError, OSError, sqlite3.Error) as exc:
        raise AnswersNotStoredError(f"{what}: storage failed ({exc})") from exc


class UnstoredAnswers:
    """Answers kept in memory after a storage failure, by form (thread-safe)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._forms: dict[FormKey, list[Answer]] = {}

    def keep(self, session_id: str, answers: Sequence[Answer]) -> None:
        with self._lock:
            self._forms[form_key(session_id, answers)] = list(answers)

    def drop(self, session_id: str, answers: Sequence[Answer]) -> None:
        with self._lock:
            self._forms.pop(form_key(session_id, answers), None)

    def get(
        self, session_id: str, questionnaire_id: str, block: int, occasion: int
    ) -> list[Answer]:
        with self._lock:
            return list(self._forms.get((session_id, questionnaire_id, block, occasion), []))

    def forms(self) -> list[FormKey]:
        with self._lock:
            return sorted(self._forms)


def describe_form(answers: Sequence[Answer]) -> str:
    a = answers[0]
    return (
        f"answers to questionnaire {a.questionnaire_id!r}"
        f" (block {a.block_index}, occasion {a.occasion})"
    )


def tell_and_hold(runner: Any, faults: Any, t_s: float, exc: AnswersNotStoredError) -> None:
    """Tell the clinician (a ``storage`` fault) and pause what can be paused."""
    faults.record(
        "storage",
        t_s,
        f"{exc}. The answers are kept in memory and the session waits: check the data"
        " folder's disk, then ask the participant to submit the form again.",
    )
    act = getattr(runner, "activity", None) if runner is not None else None
    if act is not None and not act.paused:
        # What cannot pause refuses (training; a questionnaire stays open and the protocol
        # waits for it). Anything else is a fault the clinician sees, not hidden here.
        try:
            act.pause(t_s, runner.session, reason="answers_not_stored")
        except CommandRefusedError:
            pass
        except Exception as pause_exc:
            faults.record("activity", t_s, f"pause after the storage failure: {pause_exc!r}")


def store_submission(
    runner: SessionRunner | None,
    data_root: DataRoot,
    session_id: str,
    answers: Sequence[Answer],
    *,
    lock: threading.RLock,
    now: Callable[[], float],
    unstored: UnstoredAnswers,
    faults: FaultLog,
    timeout_s: float,
) -> int:
    """Store one submission of ``session_id`` and wait (at most ``timeout_s``) for the
    commit; returns the number of items stored. Call under the engine's command lock
    (``runner``: the open session's, or None); ``lock`` is its live-state lock and
    ``now()`` the session time (s). The open session's form must be the one waiting
    and is closed by storing it; any other session gets a short-lived writer."""
    what = describe_form(answers)
    try:
        if runner is not None and runner.session.session_id == session_id:
            # Checked, stored and closed under the command lock: a skip racing this
            # submission comes either before (the answers are refused with
            # QuestionnaireClosedError, nothing stored) or after (the skip is
            # refused: no questionnaire is waiting) -- never both, never lost
            # silently. The wait for the commit is bounded (answers_timeout_s).
            with lock:
                ref, occasion = runner.questionnaire_open_for(answers)
            try:
                fut = runner.session.writer.append_answers(answers, wait=False)
            except StorageWriterError as exc:  # the writer stopped earlier
                fut = failed(exc)
            n = wait_stored(fut, timeout_s, what)
            with lock:
                runner.questionnaire_answered(now(), ref, occasion)
        else:
            store = data_root.open_session(session_id)
            with store.writer() as writer:
                n = wait_stored(writer.append_answers(answers, wait=False), timeout_s, what)
    except AnswersNotStoredError as exc:
        unstored.keep(session_id, answers)  # until stored or refused
        with lock:
            tell_and_hold(runner, faults, now(), exc)
        raise
    except (DuplicateAnswerError, QuestionnaireClosedError):
        unstored.drop(session_id, answers)  # refused: nothing to keep
        raise
    unstored.drop(session_id, answers)
    return n
