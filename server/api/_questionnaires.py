"""Questionnaire forms of a session: which one is due, validation, durable storage.

The questionnaire comes from the session's stored (resolved) protocol, so a
changed protocol file never changes a running session's form. A submission is
accepted only while the engine waits for exactly that questionnaire (id, block,
occasion); it is validated with ``server.protocol.validate_answers`` (errors per
item), stored in one durable transaction through the engine (``Engine.store_answers``:
the open session's own writer; a second submission of the same form is rejected by
storage: ``DuplicateAnswerError``), and then the engine is told
(``Engine.questionnaire_answered``) so the protocol continues.

A participant may decline the form instead (``decline``): nothing is stored in the
answers; the engine records a ``questionnaire_declined`` event (session time and UTC)
and the protocol goes on. The clinician skips a form with the runtime command
``skip_questionnaire``.

Every item is stored with its position as shown (``shown_order``, 0-based), the
time the form was shown (``shown_at_utc``, carried in a signed hidden field) and
the time it was submitted.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from server.api._services import Services
from server.protocol import Questionnaire, validate_answers
from server.runtime import QuestionnaireClosedError
from server.runtime.commands import DeclineQuestionnaire, Role
from server.storage import Answer, DuplicateAnswerError

_log = logging.getLogger(__name__)
NOT_SAVED = (
    "Your answers could not be saved just now. They are kept: please tell the"
    " experimenter, then press Submit again."
)

# A submission whose form is no longer due: its form was shown (the submission carries
# the page's signed time), so it was closed since (a skip, an aborted block) and the
# answers are not stored. The participant reads that, and what to do next.
CLOSED_BEFORE_ANSWERS = (
    "This questionnaire was closed by the study team before your answers arrived;"
    " they were not recorded. Please continue with the task."
)


class QuestionnaireUnavailableError(LookupError):
    """The session's protocol has no such questionnaire, or it is not due now."""


@dataclass(frozen=True, slots=True)
class Due:
    """The questionnaire the engine waits for."""

    questionnaire_id: str
    block_index: int
    occasion: int


@dataclass(slots=True)
class SubmitResult:
    ok: bool
    status: str  # "stored" | "declined" | "invalid" | "duplicate" | "not_due" | "storage_failed"
    errors: dict[str, str] = field(default_factory=dict)
    message: str = ""


def utc_now() -> str:
    return datetime.now(UTC).isoformat(timespec="microseconds")


def questionnaire_of(svc: Services, session_id: str, questionnaire_id: str) -> Questionnaire:
    """The questionnaire ``questionnaire_id`` of the session's resolved protocol."""
    store = svc.data_root.open_session(session_id)
    protocol = store.protocol() or {}
    raw = (protocol.get("questionnaires") or {}).get(questionnaire_id)
    if raw is None:
        raise QuestionnaireUnavailableError(
            f"the protocol of session {session_id} has no questionnaire {questionnaire_id!r}"
        )
    return Questionnaire.model_validate(raw)


def due(svc: Services, session_id: str) -> Due | None:
    """What the engine waits for in ``session_id``, or None."""
    engine = svc.engine_or_none
    snap = engine.snapshot(session_id) if engine is not None else None
    if snap is None or not snap.open or snap.session_id != session_id:
        return None
    q = snap.questionnaire
    if q is not None:
        return Due(q.id, q.block_index or 0, q.occasion or 0)
    act = snap.activity
    if act is None or act.phase != "questionnaire" or act.questionnaire is None:
        return None
    return Due(act.questionnaire, act.block_index or 0, act.occasion or 0)


def intro_for(svc: Services, session_id: str, q: Questionnaire) -> str:
    """The form's intro: the protocol's mid-block wording when the engine asks it in
    the middle of a block (every N trials), else its intro."""
    engine = svc.engine_or_none
    waiting = engine.snapshot(session_id).questionnaire if engine is not None else None
    mid = waiting is not None and waiting.id == q.id and bool(waiting.mid_block)
    return q.intro_mid_block if mid and q.intro_mid_block else q.intro


def already_answered(svc: Services, session_id: str, d: Due) -> bool:
    store = svc.data_root.open_session(session_id)
    return any(
        a.questionnaire_id == d.questionnaire_id
        and a.block_index == d.block_index
        and a.occasion == d.occasion
        for a in store.answers()
    )


def submit(
    svc: Services,
    session_id: str,
    questionnaire_id: str,
    block_index: int,
    occasion: int,
    values: dict[str, Any],
    shown_at_utc: str,
) -> SubmitResult:
    """Validate and store one form submission (see the module docstring)."""
    target = Due(questionnaire_id, block_index, occasion)
    q = questionnaire_of(svc, session_id, questionnaire_id)
    if already_answered(svc, session_id, target):
        return SubmitResult(False, "duplicate", message="These answers were already recorded.")
    if due(svc, session_id) != target:
        return SubmitResult(False, "not_due", message=CLOSED_BEFORE_ANSWERS)
    errors = validate_answers(q, values)
    if errors:
        return SubmitResult(False, "invalid", errors=errors)
    now = utc_now()
    answers = [
        Answer(
            questionnaire_id=questionnaire_id,
            block_index=block_index,
            item_id=item.id,
            value=str(values.get(item.id) or "").strip(),
            shown_order=i,
            shown_at_utc=shown_at_utc,
            answered_at_utc=now,
            occasion=occasion,
        )
        for i, item in enumerate(q.items)
    ]
    try:
        svc.engine.store_answers(session_id, answers)
    except DuplicateAnswerError:
        return SubmitResult(False, "duplicate", message="These answers were already recorded.")
    except QuestionnaireClosedError:  # skipped or declined a moment before
        return SubmitResult(False, "not_due", message=CLOSED_BEFORE_ANSWERS)
    except Exception:  # disk full, storage timeout, engine process gone: never a 500
        # The engine keeps the answers in memory and tells the clinician (a storage
        # fault); the participant's page keeps them too and may submit again.
        _log.exception("answers of session %s not stored", session_id)
        return SubmitResult(False, "storage_failed", message=NOT_SAVED)
    result = svc.engine.questionnaire_answered(session_id, questionnaire_id, occasion)
    return SubmitResult(True, "stored", message=getattr(result, "message", ""))


def decline(
    svc: Services, session_id: str, questionnaire_id: str, block_index: int, occasion: int
) -> SubmitResult:
    """The participant declines the form due now (see the module docstring); status
    "declined", "duplicate" (already answered) or "not_due"."""
    target = Due(questionnaire_id, block_index, occasion)
    questionnaire_of(svc, session_id, questionnaire_id)  # QuestionnaireUnavailableError
    if already_answered(svc, session_id, target):
        return SubmitResult(False, "duplicate", message="These answers were already recorded.")
    if due(svc, session_id) != target:
        return SubmitResult(False, "not_due", message="This questionnaire is not open now.")
    cmd = DeclineQuestionnaire(
        session_id=session_id,
        questionnaire_id=questionnaire_id,
        block_index=block_index,
        occasion=occasion,
    )
    result = svc.engine.handle(cmd, Role.PARTICIPANT)
    if not result.ok:  # e.g. the clinician skipped it a moment ago
        return SubmitResult(False, "not_due", message="This questionnaire is not open now.")
    return SubmitResult(True, "declined", message=result.message)
