"""Commands the clinician (and, for two commands, the participant) send to the engine.

A pydantic v2 discriminated union on the field ``type``; the API validates an
incoming JSON message with ``parse_command`` and hands it to
``Engine.handle(command, role)``. Which role may send which command is DATA
(``ALLOWED_COMMANDS``), so the API and its matrix test use the same table.

Every command may carry an optional ``session_id``: when given, the engine
refuses the command unless it names the session currently open, so a stale
dashboard tab cannot act on the wrong session.

Adding a command (one model per command, all in this module):

1. a ``_Cmd`` subclass here with ``type: Literal["my_command"] = "my_command"`` and its
   validated fields (units in names, bounds in ``Field``);
2. add the class to the ``Command`` union (``COMMAND_TYPES`` is derived from it);
3. if the participant may send it, add its type to ``_PARTICIPANT_ONLY`` (clinicians
   may send every other command; observers none);
4. a ``case MyCommand():`` in ``apply_command`` (``server.runtime._dispatch``): its
   final ``assert_never`` makes mypy (``make test``) fail until the case exists.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated, Any, Literal, get_args

from pydantic import AliasChoices, BaseModel, ConfigDict, Field, JsonValue, TypeAdapter

SourceKind = Literal["keyboard", "virtual", "synthetic", "lsl", "replay", "myo"]


class _Cmd(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    session_id: str | None = Field(default=None, max_length=64)


class CreateSession(_Cmd):
    """Create a session for a participant with a protocol file under ``protocols/``."""

    type: Literal["create_session"] = "create_session"
    participant_code: str = Field(min_length=1, max_length=32, pattern=r"^[A-Za-z0-9]+$")
    protocol: str = Field(
        default="paper.toml", min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+\.toml$"
    )


class OpenSession(_Cmd):
    """Open (or resume after a crash) an existing session."""

    type: Literal["open_session"] = "open_session"
    session_id: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_-]+$")


class SelectSource(_Cmd):
    """Connect the EMG source of the open session."""

    type: Literal["select_source"] = "select_source"
    kind: SourceKind
    settings: dict[str, Any] = Field(default_factory=dict)
    # Changing the source after calibration or training is refused unless confirmed
    # (the normaliser and the models were fitted to the signals of the previous one).
    confirm: bool = False


class SignalCheck(_Cmd):
    type: Literal["signal_check"] = "signal_check"


class StartCalibration(_Cmd):
    type: Literal["start_calibration"] = "start_calibration"


class StartAcquisition(_Cmd):
    type: Literal["start_acquisition"] = "start_acquisition"


class RedoRepetition(_Cmd):
    """Discard the last (or current) acquisition repetition and record it again."""

    type: Literal["redo_repetition"] = "redo_repetition"


class Train(_Cmd):
    type: Literal["train"] = "train"
    method: Literal["M", "B"]


class StartBlock(_Cmd):
    """Start the reaching block with this index in the resolved protocol's block list."""

    type: Literal["start_block"] = "start_block"
    index: int = Field(ge=0, le=1000)


class Pause(_Cmd):
    type: Literal["pause"] = "pause"


class Resume(_Cmd):
    type: Literal["resume"] = "resume"


class Abort(_Cmd):
    type: Literal["abort"] = "abort"


class AbortAndRepeat(_Cmd):
    """Abort the running trial (stored as "aborted", reason "abort_and_repeat") and run
    it again as a new attempt; refused unless ``confirm`` is true."""

    type: Literal["abort_and_repeat"] = "abort_and_repeat"
    confirm: bool = False


class Report(_Cmd):
    """Run the analysis of the open session on the server (progress on "progress",
    kind "report"); the report is then served at ``/sessions/<id>/report``."""

    type: Literal["report"] = "report"


class TaskShown(_Cmd):
    """The participant's page shows the task (canvas, cursor): trials may start.

    ``trial_index`` (0-based, as in the session payload) names the trial the page is
    ready for; an acknowledgement for an earlier trial is stale and refused."""

    type: Literal["task_shown"] = "task_shown"
    trial_index: int | None = Field(
        default=None, ge=0, le=100_000, validation_alias=AliasChoices("trial_index", "trial")
    )


class ScreenReport(_Cmd):
    """The participant's window and the scale its task page uses (sent on connect and
    on every resize): stored with every trial; a block is refused while the page says
    not every target is visible."""

    type: Literal["screen_report"] = "screen_report"
    width_px: int = Field(ge=1, le=100_000)
    height_px: int = Field(ge=1, le=100_000)
    px_per_deg: float = Field(gt=0, le=10_000, allow_inf_nan=False)
    scale: float = Field(gt=0, le=100, allow_inf_nan=False)
    targets_visible: bool


class NextStep(_Cmd):
    """Advance the protocol to its next step (clinician)."""

    type: Literal["next_step"] = "next_step"


class Ready(_Cmd):
    """The participant has read the instructions shown on their page."""

    type: Literal["ready"] = "ready"


class _QuestionnaireDecision(_Cmd):
    """Which questionnaire is meant (each field, when given, must match the one waiting,
    so a stale page cannot end another form) and an optional free-text reason."""

    # the protocol's key of the questionnaire (``[questionnaires]``), as in snapshots
    questionnaire_id: str | None = Field(default=None, min_length=1, max_length=64)
    block_index: int | None = Field(default=None, ge=0, le=1000)
    occasion: int | None = Field(default=None, ge=0, le=10_000)
    reason: str = Field(default="", max_length=500)


class DeclineQuestionnaire(_QuestionnaireDecision):
    """The participant declines the questionnaire waiting for them; the protocol goes on."""

    type: Literal["decline_questionnaire"] = "decline_questionnaire"


class SkipQuestionnaire(_QuestionnaireDecision):
    """The clinician skips the questionnaire waiting for the participant; the protocol
    goes on."""

    type: Literal["skip_questionnaire"] = "skip_questionnaire"


Command = Annotated[
    CreateSession
    | OpenSession
    | SelectSource
    | SignalCheck
    | StartCalibration
    | StartAcquisition
    | RedoRepetition
    | Train
    | StartBlock
    | Pause
    | Resume
    | Abort
    | NextStep
    | Ready
    | DeclineQuestionnaire
    | SkipQuestionnaire
    | AbortAndRepeat
    | Report
    | TaskShown
    | ScreenReport,
    Field(discriminator="type"),
]

# Commands that start an activity (``SessionRunner.prepare``) and controls of the running
# one (``SessionRunner.control``).
StartCommand = SignalCheck | StartCalibration | StartAcquisition | Train | StartBlock | NextStep
ControlKind = Literal["pause", "resume", "abort", "redo_repetition", "ready"]

_ADAPTER: TypeAdapter[Command] = TypeAdapter(Command)

# Every command's ``type``, in union order (derived: the union is the only list).
COMMAND_TYPES: tuple[str, ...] = tuple(
    str(model.model_fields["type"].default) for model in get_args(get_args(Command)[0])
)


def parse_command(data: dict[str, Any] | str | bytes) -> Command:
    """Validate a command from a dict or JSON text; raises ``pydantic.ValidationError``."""
    if isinstance(data, str | bytes):
        return _ADAPTER.validate_json(data)
    return _ADAPTER.validate_python(data)


class Role(StrEnum):
    CLINICIAN = "clinician"
    PARTICIPANT = "participant"
    OBSERVER = "observer"


# Who may send what. Observers are read-only. Participants may only say they are
# ready (instructions page), that their page shows the task, and decline the
# questionnaire put to them; they never
# drive the protocol otherwise or learn the method. The clinician skips a
# questionnaire with its own command, so the record says who ended it.
_PARTICIPANT_ONLY = frozenset({"ready", "decline_questionnaire", "task_shown", "screen_report"})
ALLOWED_COMMANDS: dict[Role, frozenset[str]] = {
    Role.CLINICIAN: frozenset(COMMAND_TYPES) - _PARTICIPANT_ONLY,
    Role.PARTICIPANT: _PARTICIPANT_ONLY,
    Role.OBSERVER: frozenset(),
}


def is_allowed(role: Role | str, command_type: str) -> bool:
    """True when ``role`` may send a command of ``command_type``."""
    try:
        r = Role(role)
    except ValueError:
        return False
    return command_type in ALLOWED_COMMANDS[r]


class CommandResult(BaseModel):
    """The engine's answer to a command; ``data`` is JSON (e.g. ``{"session_id", "phase"}``)."""

    model_config = ConfigDict(frozen=True)
    ok: bool
    message: str = ""
    data: dict[str, JsonValue] = Field(default_factory=dict)
