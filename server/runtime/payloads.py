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

import enum
import typing
from collections.abc import Mapping
from typing import Annotated, Any, ClassVar

import msgspec


class Visibility(enum.Enum):
    """Who may receive a payload field."""

    PARTICIPANT = "participant"  # the participant's task page (and everyone else)
    STAFF = "staff"  # clinician and observers only


PARTICIPANT = Visibility.PARTICIPANT
STAFF = Visibility.STAFF

JsonDict = dict[str, Any]


def _holds_payload(hint: object) -> bool:
    if isinstance(hint, type):
        return issubclass(hint, Payload)
    return any(_holds_payload(arg) for arg in typing.get_args(hint))


def _marking(hint: object) -> Visibility | None:
    for meta in getattr(hint, "__metadata__", ()):
        if isinstance(meta, Visibility):
            return meta
    return None


class Payload(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Base of every live payload (see the module docstring)."""

    audience: ClassVar[Visibility] = PARTICIPANT
    participant_fields: ClassVar[tuple[str, ...]] = ()
    nested_fields: ClassVar[tuple[str, ...]] = ()  # participant fields that hold payloads

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        # (msgspec sets __struct_fields__ only after this hook: read the annotations)
        hints = typing.get_type_hints(cls, include_extras=True)
        shown: list[str] = []
        for name, hint in hints.items():
            if typing.get_origin(hint) is ClassVar:
                continue
            mark = _marking(hint)
            if mark is None:
                raise TypeError(
                    f"{cls.__name__}.{name}: mark the field Annotated[..., PARTICIPANT] or "
                    "Annotated[..., STAFF] (who may see it)"
                )
            if mark is PARTICIPANT:
                shown.append(name)
        cls.participant_fields = tuple(shown)
        cls.nested_fields = tuple(n for n in shown if _holds_payload(hints[n]))

    def to_wire(self) -> JsonDict:
        """Everything, JSON-ready (clinician, observers)."""
        out: JsonDict = msgspec.to_builtins(self, enc_hook=_enc_hook)
        return out

    def participant(self) -> JsonDict | None:
        """The participant-visible fields (None: the participant gets nothing of it)."""
        if self.audience is not PARTICIPANT:
            return None
        # one conversion (numpy values as numbers); nested payloads below
        wire: JsonDict = msgspec.to_builtins(self, enc_hook=_enc_hook)
        out = {name: wire[name] for name in self.participant_fields}
        for name in self.nested_fields:
            out[name] = _shown(getattr(self, name))
        return out

    # Read access by wire name, for tools and tests (``frame["q_f_deg"]``).
    def __getitem__(self, key: str) -> Any:
        return self.to_wire()[key]

    def get(self, key: str, default: Any = None) -> Any:
        return self.to_wire().get(key, default)

    def keys(self) -> list[str]:
        return list(self.to_wire())


def _shown(value: object) -> object:
    if isinstance(value, Payload):
        return value.participant()
    if isinstance(value, list | tuple):
        return [_shown(v) for v in value]
    return msgspec.to_builtins(value, enc_hook=_enc_hook)


def participant_view(payload: Payload | None) -> JsonDict | None:
    """What the participant may receive of ``payload`` (None: nothing)."""
    return None if payload is None else payload.participant()


class _Detailed(Payload, kw_only=True):
    """A payload whose ``detail`` mapping (staff only) is merged into the wire form."""

    detail: Annotated[JsonDict, STAFF] = {}

    def to_wire(self) -> JsonDict:
        out: JsonDict = msgspec.to_builtins(self, enc_hook=_enc_hook)
        detail = out.pop("detail", None) or {}
        return {**out, **{k: v for k, v in detail.items() if k not in out}}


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


class Snapshot(SessionInfo, kw_only=True):
    """The engine's full state for a (re)connecting client (``EngineAPI.snapshot``).

    A closed one (``open`` false) has only ``session_id``, ``phase``, ``loop``,
    ``health`` and ``allowed_commands`` filled."""

    open: Annotated[bool, PARTICIPANT] = False
    state: Annotated[StateFrame | None, PARTICIPANT] = None
    session: Annotated[JsonDict | None, STAFF] = None
    progress: Annotated[JsonDict | None, STAFF] = None
    progress_by_kind: Annotated[dict[str, JsonDict], STAFF] = {}
    recent_events: Annotated[list[JsonDict], STAFF] = []
    faults: Annotated[dict[str, int], STAFF] = {}
    # one row per fault kind: fault, count, first_t_s, last_t_s, message, explanation
    fault_summary: Annotated[list[JsonDict], STAFF] = []
    # what each finished step produced: {key: {title, ...fields with units in names}}
    results: Annotated[dict[str, JsonDict], STAFF] = {}
    loop: Annotated[JsonDict, STAFF] = {}
    health: Annotated[JsonDict | None, STAFF] = None
    publish: Annotated[JsonDict, STAFF] = {}
    samples_written: Annotated[dict[str, int], STAFF] = {}
    resume_point: Annotated[JsonDict | None, STAFF] = None


# ----- "events" -------------------------------------------------------------------------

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


class Event(_Detailed, kw_only=True):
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


# ----- "progress" -----------------------------------------------------------------------


class AcquisitionProgress(Payload, kw_only=True):
    """ "repetition X of Y" of the training-data acquisition."""

    kind: Annotated[str, PARTICIPANT] = "acquisition"
    session_id: Annotated[str | None, PARTICIPANT] = None
    repetition: Annotated[int, PARTICIPANT] = 0
    of: Annotated[int, PARTICIPANT] = 0
    n_repetitions: Annotated[int, PARTICIPANT] = 0
    text: Annotated[str, PARTICIPANT] = ""
    axis: Annotated[str | None, PARTICIPANT] = None
    cocontraction: Annotated[str | None, PARTICIPANT] = None
    running: Annotated[bool, PARTICIPANT] = False
    can_redo: Annotated[bool, STAFF] = False
    t_s: Annotated[float | None, STAFF] = None


class CalibrationProgress(Payload, kw_only=True):
    """The calibration's current contraction or rest."""

    kind: Annotated[str, PARTICIPANT] = "calibration"
    session_id: Annotated[str | None, PARTICIPANT] = None
    contraction: Annotated[str, PARTICIPANT] = ""
    index: Annotated[int, PARTICIPANT] = 0
    number: Annotated[int, PARTICIPANT] = 0
    of: Annotated[int, PARTICIPANT] = 0
    count: Annotated[int, PARTICIPANT] = 0
    contracting: Annotated[bool, PARTICIPANT] = False
    phase_s: Annotated[float, PARTICIPANT] = 0.0
    remaining_s: Annotated[float, PARTICIPANT] = 0.0
    instruction: Annotated[str | None, STAFF] = None
    t_s: Annotated[float | None, STAFF] = None


class StaffProgress(_Detailed, kw_only=True):
    """Progress the participant does not see (training, signal check, reports ...)."""

    audience: ClassVar[Visibility] = STAFF
    kind: Annotated[str, STAFF]
    session_id: Annotated[str | None, STAFF] = None


Progress = AcquisitionProgress | CalibrationProgress | StaffProgress


def make_progress(kind: str, session_id: str | None, info: Mapping[str, object]) -> Progress:
    """The typed progress message of ``kind`` (unknown fields raise ``TypeError``)."""
    if kind == "acquisition":
        return AcquisitionProgress(session_id=session_id, **info)  # type: ignore[arg-type]
    if kind == "calibration":
        return CalibrationProgress(session_id=session_id, **info)  # type: ignore[arg-type]
    return StaffProgress(kind=kind, session_id=session_id, detail=dict(info))


class StaffMessage(_Detailed, kw_only=True):
    """Any other published message (e.g. the engine's health): staff only."""

    audience: ClassVar[Visibility] = STAFF
    session_id: Annotated[str | None, STAFF] = None


# ----- JSON -----------------------------------------------------------------------------


def _enc_hook(obj: object) -> object:
    tolist = getattr(obj, "tolist", None)  # numpy scalars and arrays
    if callable(tolist):
        return tolist()
    return str(obj)


_ENCODER = msgspec.json.Encoder(enc_hook=_enc_hook)


def encode_json(obj: object) -> bytes:
    """Strict JSON: payloads as ``to_wire``, non-finite floats as null, numpy as numbers."""
    if isinstance(obj, Payload):
        obj = obj.to_wire()
    return _ENCODER.encode(obj)
