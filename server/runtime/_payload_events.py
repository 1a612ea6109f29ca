"""The ``"events"`` topic: every event kind with its audience, and the Event payload."""

from collections.abc import Mapping
from typing import Annotated, Any

from server.runtime._payload_base import PARTICIPANT, STAFF, Detailed, JsonDict, Visibility

# Who receives events of each kind. A kind missing here reaches staff only (and a test
# fails for every kind the runtime emits that is not listed).
# the reaching task as the participant sees it
_PARTICIPANT_EVENTS = (
    "trial_start", "target_shown", "target_entered", "target_left", "dwell_reset", "near_miss",
    "success", "timeout", "paused", "resumed", "rep_start", "rep_end", "questionnaire_shown",
    "questionnaire_answered", "questionnaire_declined", "questionnaire_skipped",
    "questionnaire_closed", "task_shown", "participant_ready",
)  # fmt: skip
# protocol structure, methods, force field, faults, sources, training
_STAFF_EVENTS = (
    "session_created", "session_reopened", "session_resumed", "engine_restarted", "fault",
    "source_selected", "source_stalled", "source_recovered", "source_connecting",
    "source_connected", "source_lost", "source_reconnected", "source_ended", "source_stopped",
    "source_error", "step_done", "step_reopened", "activity_end", "auto_advance_refused",
    "signal_check_start", "signal_check_done", "calibration_start", "calibration_done",
    "calibration_failed", "contraction_start", "contraction_end", "contraction_aborted",
    "contraction_redo", "acquisition_start", "acquisition_end", "acquisition_done",
    "acquisition_aborted", "rep_aborted", "redo", "training_start", "training_done",
    "training_aborted", "training_failed", "block_start", "block_segment_start",
    "block_segment_end", "block_end", "block_aborted", "trial_end", "trial_aborted",
    "field_on", "field_off", "report_start", "report_done", "report_failed",
    "participant_screen",
)  # fmt: skip
EVENT_KINDS: Mapping[str, Visibility] = {
    **dict.fromkeys(_PARTICIPANT_EVENTS, PARTICIPANT),
    **dict.fromkeys(_STAFF_EVENTS, STAFF),
}


class Event(Detailed, kw_only=True):
    """A stored and published event (``"events"`` topic); ``detail`` is kind-specific."""

    kind: Annotated[str, PARTICIPANT]
    t_s: Annotated[float | None, PARTICIPANT] = None
    session_id: Annotated[str | None, PARTICIPANT] = None
    block_index: Annotated[int | None, PARTICIPANT] = None
    trial_index: Annotated[int | None, PARTICIPANT] = None
    questionnaire: Annotated[str | None, PARTICIPANT] = None
    occasion: Annotated[int | None, PARTICIPANT] = None
    outcome: Annotated[str | None, PARTICIPANT] = None  # of a trial or a questionnaire
    by: Annotated[str | None, PARTICIPANT] = None  # who declined or skipped a questionnaire

    def participant(self) -> JsonDict | None:
        if EVENT_KINDS.get(self.kind) is not PARTICIPANT:
            return None
        return super().participant()


def make_event(
    kind: str,
    t_s: float | None,
    session_id: str | None,
    body: Mapping[str, object],
    *,
    block_index: int | None = None,
    trial_index: int | None = None,
) -> Event:
    """An Event from a kind-specific body; the body's common keys fill the fields."""
    detail = dict(body)
    common: dict[str, Any] = {"block_index": block_index, "trial_index": trial_index}
    for key in ("block_index", "trial_index", "questionnaire", "occasion", "outcome", "by"):
        if key in detail:
            common[key] = detail.pop(key)
    return Event(kind=kind, t_s=t_s, session_id=session_id, detail=detail, **common)
