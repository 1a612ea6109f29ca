"""Inbound websocket messages: pydantic models and the per-role allow-list.

Every message is one JSON object with a string ``type``:

- ``ping`` / ``pong`` (all roles): liveness, ``{"type": "pong", "id": n}``
  answers the server's ``ping``.
- ``command`` (clinician; participant for ``ready`` and ``decline_questionnaire``):
  ``{"type": "command", "id": "c1", "command": {"type": "pause", ...}}``; the
  inner command is the runtime's ``Command`` union and is checked against the
  runtime's ``ALLOWED_COMMANDS`` table before it is even parsed.
- ``virtual_emg`` (participant): the keyboard/mouse virtual EMG message of
  ``server.acquisition.keyboard``.
- ``questionnaire`` (participant): a form submission, handled exactly like the
  HTML form post.

Observers send nothing but ``pong``/``ping``.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from server.acquisition.keyboard import VirtualEmgInput
from server.api._strictjson import NonFiniteNumberError, loads_finite
from server.runtime.commands import Role

MsgId = Annotated[int, Field(ge=0, lt=2**53)] | Annotated[str, Field(max_length=64)] | None


class _Msg(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PingMsg(_Msg):
    type: Literal["ping"]
    id: MsgId = None


class PongMsg(_Msg):
    type: Literal["pong"]
    id: MsgId = None


class CommandMsg(_Msg):
    type: Literal["command"]
    id: MsgId = None
    command: dict[str, Any]
    # Set by a page that may send the same command again after a reconnect (it cannot
    # know whether the first one ran): one key runs once (``server.api._replies``). At
    # least 16 characters, so that a per-page counter ("c1") can never pass for one.
    idempotency_key: Annotated[str, Field(pattern=r"^[A-Za-z0-9_-]{16,64}$")] | None = None


class QuestionnaireMsg(_Msg):
    type: Literal["questionnaire"]
    id: MsgId = None
    questionnaire_id: Annotated[str, Field(pattern=r"^[A-Za-z][A-Za-z0-9_]*$", max_length=32)]
    block_index: Annotated[int, Field(ge=0, le=1000)]
    occasion: Annotated[int, Field(ge=0, le=10_000)] = 0
    answers: Annotated[dict[Annotated[str, Field(max_length=32)], str], Field(max_length=64)]


class TaskShownMsg(_Msg):
    """The participant's page shows the task now (after the instructions, a form, a
    reload): the engine starts the segment's trials only after this. ``trial`` (or
    ``trial_index``) is the session payload's 0-based ``trial_index``."""

    type: Literal["task_shown"]
    id: MsgId = None
    trial: Annotated[int, Field(ge=0, le=100_000)] | None = None
    trial_index: Annotated[int, Field(ge=0, le=100_000)] | None = None


class ScreenMsg(_Msg):
    """The participant's window and the scale the task page uses (on connect and on
    every resize); stored with each trial."""

    type: Literal["screen"]
    id: MsgId = None
    width_px: Annotated[int, Field(ge=1, le=100_000)]
    height_px: Annotated[int, Field(ge=1, le=100_000)]
    px_per_deg: Annotated[float, Field(gt=0, le=10_000, allow_inf_nan=False)]
    scale: Annotated[float, Field(gt=0, le=100, allow_inf_nan=False)]
    targets_visible: bool


MODELS: dict[str, type[BaseModel]] = {
    "screen": ScreenMsg,
    "task_shown": TaskShownMsg,
    "ping": PingMsg,
    "pong": PongMsg,
    "command": CommandMsg,
    "virtual_emg": VirtualEmgInput,
    "questionnaire": QuestionnaireMsg,
}

ALLOWED_MESSAGES: dict[Role, frozenset[str]] = {
    Role.CLINICIAN: frozenset({"ping", "pong", "command"}),
    Role.PARTICIPANT: frozenset(
        {"ping", "pong", "command", "virtual_emg", "questionnaire", "task_shown", "screen"}
    ),
    Role.OBSERVER: frozenset({"ping", "pong"}),
}


class InboundError(ValueError):
    """A message that cannot be accepted: ``code`` is sent to the client with the text."""

    def __init__(self, code: str, message: str, msg_id: Any = None) -> None:
        super().__init__(message)
        self.code = code
        self.msg_id = msg_id

    def to_client(self) -> dict[str, Any]:
        out: dict[str, Any] = {"type": "error", "code": self.code, "message": str(self)}
        if self.msg_id is not None:
            out["id"] = self.msg_id
        return out


def _first_error(exc: ValidationError) -> str:
    err = exc.errors()[0]
    where = ".".join(str(p) for p in err["loc"]) or "message"
    return f"{where}: {err['msg']}"


def parse_inbound(text: str | bytes, role: Role, max_bytes: int) -> BaseModel:
    """Validate one inbound frame for ``role``; raises InboundError (never anything else)."""
    size = len(text.encode() if isinstance(text, str) else text)
    if size > max_bytes:
        raise InboundError("too_large", f"message of {size} bytes exceeds {max_bytes} bytes")
    try:
        data = loads_finite(text)
    except NonFiniteNumberError as exc:  # NaN/Infinity: JSON has no such numbers
        raise InboundError("invalid", str(exc)) from None
    except (ValueError, UnicodeDecodeError, RecursionError):
        raise InboundError("malformed", "message is not valid JSON") from None
    if not isinstance(data, dict) or not isinstance(data.get("type"), str):
        raise InboundError("malformed", "message must be a JSON object with a string 'type'")
    raw_id = data.get("id")
    msg_id = raw_id if isinstance(raw_id, int | str) and len(str(raw_id)) <= 64 else None
    kind = data["type"]
    if kind not in MODELS:
        raise InboundError("unknown_type", f"unknown message type {kind[:40]!r}", msg_id)
    if kind not in ALLOWED_MESSAGES[role]:
        raise InboundError("forbidden", f"role {role.value} may not send {kind!r}", msg_id)
    try:
        return MODELS[kind].model_validate(data)
    except ValidationError as exc:
        raise InboundError("invalid", _first_error(exc), msg_id) from None
