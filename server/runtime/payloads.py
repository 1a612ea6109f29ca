"""Typed live payloads: frames, session messages, events, progress and snapshots.

Every field of every payload says who may see it, ``Annotated[T, PARTICIPANT]`` or
``Annotated[T, STAFF]`` (clinician and observers). The participant's view
(:func:`participant_view`) is derived from that marking alone, so there is one
blinding rule, not a hand-kept allow-list per place: the participant must never learn
whether M or B runs (no method, block names, plan, model outputs q_r, K, D, torques or
activations, no force-field events). A payload class with an unmarked field raises
``TypeError`` when it is defined (``tests/runtime/test_payloads.py`` also checks every
class), and constructing a payload with an unknown field raises ``TypeError``.

Wire format (``to_wire``, what clinicians and observers receive; JSON by
:func:`encode_json`): every field by name; ``detail`` (events, staff progress) is
merged into the top level, as the pages expect. Non-finite floats become ``null``
and numpy values numbers or lists (strict JSON that browsers parse).

Adding a field: add it to the Struct below with its marking (and a default); the
activity or engine code that fills it passes it by name. Adding an event kind: add it
to ``EVENT_KINDS`` with its audience (a test fails for a kind the runtime emits that
is not listed). Whole messages: ``audience`` says whether the participant receives the
message at all (``PARTICIPANT`` means: its participant-marked fields).
"""

# The payloads are msgspec Structs, which copy a mutable default for every instance;
# ruff cannot see that through the base class imported from _payload_base.
# ruff: noqa: RUF012

from collections.abc import Mapping
from typing import Annotated, ClassVar

import msgspec

from server.runtime._payload_base import (
    PARTICIPANT,
    STAFF,
    Detailed,
    JsonDict,
    Payload,
    Visibility,
    encode_json,
    participant_view,
)
from server.runtime._payload_events import EVENT_KINDS, Event, make_event
from server.runtime._payload_health import (
    EngineHealth,
    EngineStats,
    GcPauses,
    HealthBudget,
    LoopInfo,
)
from server.runtime._payload_progress import (
    AcquisitionProgress,
    CalibrationProgress,
    Progress,
    StaffProgress,
    make_progress,
)

__all__ = [
    "EVENT_KINDS",
    "PARTICIPANT",
    "STAFF",
    "AcquisitionProgress",
    "ActivityInfo",
    "CalibrationProgress",
    "EngineHealth",
    "EngineStats",
    "Event",
    "FaultRow",
    "GcPauses",
    "HealthBudget",
    "JsonDict",
    "LoopInfo",
    "Payload",
    "Progress",
    "QuestionnaireDue",
    "ResumeInfo",
    "ScreenInfo",
    "SessionInfo",
    "Snapshot",
    "StaffMessage",
    "StaffProgress",
    "StateFrame",
    "Visibility",
    "encode_json",
    "make_event",
    "make_progress",
    "participant_view",
    "session_info",
]


# ----- "state": the live frame ----------------------------------------------------------


class StateFrame(Payload, kw_only=True):
    """One live frame (``"state"`` topic, <= 60 Hz); angles in degrees, SI otherwise."""

    t_s: Annotated[float, PARTICIPANT]
    seq: Annotated[int, PARTICIPANT]
    session_id: Annotated[str, PARTICIPANT]
    phase: Annotated[str, PARTICIPANT]
    # what the task page draws
    q_f_deg: Annotated[float | None, PARTICIPANT] = None
    target_deg: Annotated[float | None, PARTICIPANT] = None
    trial_index: Annotated[int | None, PARTICIPANT] = None
    trials_in_block: Annotated[int | None, PARTICIPANT] = None
    dwell_progress: Annotated[float, PARTICIPANT] = 0.0
    in_target: Annotated[bool | None, PARTICIPANT] = None
    instruction: Annotated[str | None, PARTICIPANT] = None
    cue_deg: Annotated[float | None, PARTICIPANT] = None
    cue_urd_deg: Annotated[float | None, PARTICIPANT] = None
    cue_axis: Annotated[str | None, PARTICIPANT] = None
    repetition: Annotated[int | None, PARTICIPANT] = None
    repetitions: Annotated[int | None, PARTICIPANT] = None
    questionnaire: Annotated[str | None, PARTICIPANT] = None
    waiting_for_participant: Annotated[bool | None, PARTICIPANT] = None
    awaiting_task_shown: Annotated[bool | None, PARTICIPANT] = None
    task_phase: Annotated[str | None, PARTICIPANT] = None
    # the controller's state and diagnostics: they would tell M from B
    q_r_deg: Annotated[float | None, STAFF] = None
    k_nm_rad: Annotated[float | None, STAFF] = None
    d_nm_s_rad: Annotated[float | None, STAFF] = None
    tau_f_nm: Annotated[float | None, STAFF] = None
    tau_ext_nm: Annotated[float | None, STAFF] = None
    activations: Annotated[list[float], STAFF] = []
    emg_rms: Annotated[list[float], STAFF] = []
    emg_t_s: Annotated[float | None, STAFF] = None
    arrival_t_s: Annotated[float | None, STAFF] = None
    source_state: Annotated[str | None, STAFF] = None
    source_stalled: Annotated[bool, STAFF] = False
    target_visible: Annotated[bool, STAFF] = False
    paused: Annotated[bool, STAFF] = False
    block_index: Annotated[int | None, STAFF] = None
    n_trials: Annotated[int | None, STAFF] = None
    cocontraction: Annotated[str | None, STAFF] = None


# ----- "session": the session's phase, plan and activity ---------------------------------


class ScreenInfo(Payload, kw_only=True):
    """The task page's geometry (protocol ``[screen]``, targets and start)."""

    px_per_deg: Annotated[float, PARTICIPANT]
    px_per_dp: Annotated[float, PARTICIPANT]
    cursor_radius_dp: Annotated[float, PARTICIPANT]
    target_radius_dp: Annotated[float, PARTICIPANT]
    axis_limit_deg: Annotated[float, PARTICIPANT]
    targets_deg: Annotated[list[float], PARTICIPANT] = []
    start_deg: Annotated[float | None, PARTICIPANT] = None


class QuestionnaireDue(Payload, kw_only=True):
    """The questionnaire the session waits for (the protocol's key ``id``)."""

    id: Annotated[str, PARTICIPANT]
    block_index: Annotated[int | None, PARTICIPANT] = None
    occasion: Annotated[int | None, PARTICIPANT] = None
    after_trial: Annotated[int | None, PARTICIPANT] = None
    mid_block: Annotated[bool | None, PARTICIPANT] = None


class ActivityInfo(Payload, kw_only=True):
    """The running activity (``Activity.describe``)."""

    phase: Annotated[str, PARTICIPANT]
    paused: Annotated[bool, PARTICIPANT] = False
    questionnaire: Annotated[str | None, PARTICIPANT] = None
    block_index: Annotated[int | None, PARTICIPANT] = None
    occasion: Annotated[int | None, PARTICIPANT] = None
    after_trial: Annotated[int | None, PARTICIPANT] = None
    mid_block: Annotated[bool | None, PARTICIPANT] = None
    awaiting_task_shown: Annotated[bool | None, PARTICIPANT] = None
    step_index: Annotated[int | None, STAFF] = None
    block_name: Annotated[str | None, STAFF] = None
    normalizer_source: Annotated[str | None, STAFF] = None


class SessionInfo(Payload, kw_only=True):
    """The ``"session"`` topic: phase, plan and activity (``SessionRunner.describe``)."""

    session_id: Annotated[str | None, PARTICIPANT] = None
    t_s: Annotated[float | None, PARTICIPANT] = None
    phase: Annotated[str, PARTICIPANT] = "idle"
    activity: Annotated[ActivityInfo | None, PARTICIPANT] = None
    step_index: Annotated[int | None, PARTICIPANT] = None
    step_kind: Annotated[str | None, PARTICIPANT] = None
    # the block's condition: "force_field" would tell the participant the field is on
    block_kind: Annotated[str | None, STAFF] = None
    instructions: Annotated[str | None, PARTICIPANT] = None
    awaiting_ready: Annotated[bool, PARTICIPANT] = False
    awaiting_task_shown: Annotated[bool | None, PARTICIPANT] = None
    paused: Annotated[bool, PARTICIPANT] = False
    questionnaire: Annotated[QuestionnaireDue | None, PARTICIPANT] = None
    n_trials: Annotated[int | None, PARTICIPANT] = None
    trial_index: Annotated[int | None, PARTICIPANT] = None
    screen: Annotated[ScreenInfo | None, PARTICIPANT] = None
    message: Annotated[str | None, PARTICIPANT] = None
    # the protocol's structure names blocks and methods
    next_step: Annotated[JsonDict | None, STAFF] = None
    # the running block (0-based index into the protocol's blocks; pages show it + 1)
    block_index: Annotated[int | None, STAFF] = None
    plan: Annotated[list[JsonDict], STAFF] = []
    steps_done: Annotated[list[int], STAFF] = []
    # None: not part of this message (the dashboard keeps its buttons as they are)
    allowed_commands: Annotated[list[JsonDict] | None, STAFF] = None


def session_info(describe: Mapping[str, object]) -> SessionInfo:
    """The typed "session" message from ``SessionRunner.describe()`` (plus ``session_id``,
    ``t_s``); a key that no field classifies raises ``msgspec.ValidationError``."""
    return msgspec.convert(describe, SessionInfo)


# ----- the snapshot ---------------------------------------------------------------------


class FaultRow(Payload, kw_only=True):
    """One fault kind of the session (``FaultLog.summary``): how often, first and last
    time [s, session clock], the last message and what the fault means."""

    fault: Annotated[str, STAFF]
    count: Annotated[int, STAFF]
    first_t_s: Annotated[float | None, STAFF] = None
    last_t_s: Annotated[float | None, STAFF] = None
    message: Annotated[str, STAFF] = ""
    explanation: Annotated[str, STAFF] = ""


class ResumeInfo(Payload, kw_only=True):
    """Where a resumed session continues: trial ``trial_index`` (0-based) of block
    ``block_index``; ``clean_shutdown`` false if its last writer never closed."""

    block_index: Annotated[int, STAFF]
    trial_index: Annotated[int, STAFF]
    clean_shutdown: Annotated[bool, STAFF]


class Snapshot(SessionInfo, kw_only=True):
    """The engine's full state for a (re)connecting client (``EngineAPI.snapshot``).

    A closed one (``open`` false) has only ``session_id``, ``phase``, ``loop``,
    ``health`` and ``allowed_commands`` filled (``loop`` None while the engine process
    is down)."""

    open: Annotated[bool, PARTICIPANT] = False
    state: Annotated[StateFrame | None, PARTICIPANT] = None
    session: Annotated[JsonDict | None, STAFF] = None
    progress: Annotated[JsonDict | None, STAFF] = None
    progress_by_kind: Annotated[dict[str, JsonDict], STAFF] = {}
    recent_events: Annotated[list[JsonDict], STAFF] = []
    faults: Annotated[dict[str, int], STAFF] = {}
    fault_summary: Annotated[list[FaultRow], STAFF] = []  # by first occurrence
    # what each finished step produced: {key: {title, ...fields with units in names}}
    results: Annotated[dict[str, JsonDict], STAFF] = {}
    loop: Annotated[LoopInfo | None, STAFF] = None
    health: Annotated[EngineHealth | None, STAFF] = None
    publish: Annotated[dict[str, int], STAFF] = {}  # the publish pump's counters
    samples_written: Annotated[dict[str, int], STAFF] = {}
    resume_point: Annotated[ResumeInfo | None, STAFF] = None


class StaffMessage(Detailed, kw_only=True):
    """Any other published message (e.g. the engine's health): staff only."""

    audience: ClassVar[Visibility] = STAFF
    session_id: Annotated[str | None, STAFF] = None
