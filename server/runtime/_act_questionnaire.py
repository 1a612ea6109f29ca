"""A questionnaire between trial segments: the runner waits for the participant's answers.

The API renders the form (``snapshot()["activity"]`` names the questionnaire, block
and occasion), validates and stores the answers (``Engine.store_answers``), then calls
``Engine.questionnaire_answered(session_id, ref, occasion)``; this activity then ends
as "completed".

Answering is voluntary: the participant may decline the form (command
``decline_questionnaire``) and the clinician may skip it (``skip_questionnaire``).
Either ends the activity without answers, with outcome "declined" or "skipped" and
an event of the same name (``questionnaire_declined`` / ``questionnaire_skipped``:
session time ``t_s``, wall time ``at_utc``, who, the reason if one was given); the
plan step counts as done, so the protocol goes on exactly as after answers.
"""

from __future__ import annotations

from typing import Any, Literal

from server.runtime._activity import Activity, CommandRefusedError
from server.runtime._session import LiveSession
from server.task import QuestionnaireStep

DeclinedBy = Literal["participant", "clinician"]

# Who ended the form without answers -> (activity outcome, event kind).
_DECLINE_OUTCOMES: dict[str, tuple[str, str]] = {
    "participant": ("declined", "questionnaire_declined"),
    "clinician": ("skipped", "questionnaire_skipped"),
}


class Questionnaire(Activity):
    phase = "questionnaire"

    def __init__(self, step: QuestionnaireStep, occasion: int, *, mid_block: bool = False) -> None:
        super().__init__()
        self.step = step
        self.step_index = step.index
        self.occasion = occasion
        # asked after some of the block's trials (every N trials), not at its end: the
        # form's wording then speaks of "the trials you have just done"
        self.mid_block = mid_block

    def info(self) -> dict[str, Any]:
        s = self.step
        return {
            "questionnaire": s.ref,
            "block_index": s.block_index,
            "block_name": s.block_name,
            "after_trial": s.after_trial,
            "occasion": self.occasion,
            "mid_block": self.mid_block,
        }

    def _closed(self, t_s: float, session: LiveSession, outcome: str, by: str) -> None:
        """The one event both sides act on: the form is closed (answered, declined or
        skipped); the participant's page leaves the form at once."""
        payload = {**self.info(), "outcome": outcome, "by": by}
        session.emit("questionnaire_closed", t_s, payload, block_index=self.step.block_index)

    def start(self, t_s: float, session: LiveSession) -> None:
        session.emit("questionnaire_shown", t_s, self.info(), block_index=self.step.block_index)

    def _check(self, ref: str | None, block_index: int | None, occasion: int | None) -> None:
        """Refuse a request that names another form than the one waiting (None: any)."""
        s = self.step
        if (
            (ref is not None and ref != s.ref)
            or (block_index is not None and block_index != s.block_index)
            or (occasion is not None and occasion != self.occasion)
        ):
            raise CommandRefusedError(
                f"That is not the questionnaire open now: questionnaire {s.ref!r} of block"
                f" {s.block_index + 1} (its form {self.occasion + 1} in the block) is waiting."
            )

    def answered(self, t_s: float, session: LiveSession, ref: str, occasion: int | None) -> None:
        self._check(ref, None, occasion)
        session.emit("questionnaire_answered", t_s, self.info(), block_index=self.step.block_index)
        self.done, self.outcome = True, "completed"
        self._closed(t_s, session, "answered", "participant")

    def declined(
        self,
        t_s: float,
        session: LiveSession,
        *,
        by: DeclinedBy,
        at_utc: str,
        ref: str | None = None,
        block_index: int | None = None,
        occasion: int | None = None,
        reason: str = "",
    ) -> None:
        """End the form without answers (see the module docstring); ``t_s`` session
        time [s], ``at_utc`` ISO 8601 wall time of the decision."""
        self._check(ref, block_index, occasion)
        outcome, kind = _DECLINE_OUTCOMES[by]
        payload = {**self.info(), "by": by, "at_utc": at_utc, "reason": reason.strip()}
        session.emit(kind, t_s, payload, block_index=self.step.block_index)
        self.done, self.outcome = True, outcome
        self._closed(t_s, session, outcome, by)

    def frame(self, t_s: float) -> dict[str, Any]:
        return {"questionnaire": self.step.ref, "block_index": self.step.block_index}

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), **self.info()}
