"""The calls ``EngineProcess`` makes to its engine, as typed requests over the pipe.

One frozen request per ``EngineAPI`` method (plus ``ToolCall`` for tools and
``StopCall``); the child applies it with :func:`apply`, an exhaustive ``match``, so a
request without a case is a mypy error, and nothing is looked up by name.

Adding an engine method that the web layer calls through ``EngineProcess``: add it to
``ports.EngineAPI``, a request class here (fields = the arguments), the class to
``EngineCall``, a ``case`` in ``apply`` and the ``EngineProcess`` method that sends it.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, assert_never

from server.runtime.commands import Command, Role

if TYPE_CHECKING:
    from server.runtime.ports import EngineAPI
    from server.storage import Answer


@dataclass(frozen=True, slots=True)
class HandleCall:
    command: Command
    role: Role


@dataclass(frozen=True, slots=True)
class SnapshotCall:
    session_id: str | None


@dataclass(frozen=True, slots=True)
class SessionsCall:
    pass


@dataclass(frozen=True, slots=True)
class VirtualInputCall:
    session_id: str
    msg: Mapping[str, object] | str | bytes


@dataclass(frozen=True, slots=True)
class StoreAnswersCall:
    session_id: str
    answers: tuple[Answer, ...]


@dataclass(frozen=True, slots=True)
class QuestionnaireAnsweredCall:
    session_id: str
    questionnaire: str
    occasion: int | None


@dataclass(frozen=True, slots=True)
class StatsCall:
    pass


@dataclass(frozen=True, slots=True)
class ToolCall:
    """``func(engine, *args)`` for tools such as the benchmark (``"module:function"``)."""

    func: str
    args: tuple[object, ...] = ()


@dataclass(frozen=True, slots=True)
class StopCall:
    pass


EngineCall = (
    HandleCall
    | SnapshotCall
    | SessionsCall
    | VirtualInputCall
    | StoreAnswersCall
    | QuestionnaireAnsweredCall
    | StatsCall
    | ToolCall
    | StopCall
)


def resolve(path: str) -> object:
    """The object named ``"module:name"`` (the engine factory, a tool function)."""
    module, _, name = path.partition(":")
    if not module or not name:
        raise ValueError(f"expected 'module:function', got {path!r}")
    found: object = getattr(importlib.import_module(module), name)
    return found


def apply(engine: EngineAPI, call: EngineCall) -> object:
    """Run ``call`` on ``engine`` (in the engine process); its result is sent back."""
    match call:
        case HandleCall(command=command, role=role):
            return engine.handle(command, role)
        case SnapshotCall(session_id=session_id):
            return engine.snapshot(session_id)
        case SessionsCall():
            return engine.sessions()
        case VirtualInputCall(session_id=session_id, msg=msg):
            return engine.virtual_input(session_id, msg)
        case StoreAnswersCall(session_id=session_id, answers=answers):
            return engine.store_answers(session_id, answers)
        case QuestionnaireAnsweredCall(session_id=sid, questionnaire=q, occasion=occasion):
            return engine.questionnaire_answered(sid, q, occasion)
        case StatsCall():
            return engine.stats()
        case ToolCall(func=func, args=args):
            tool = resolve(func)
            if not callable(tool):
                raise ValueError(f"{func} is not a function")
            return tool(engine, *args)
        case StopCall():
            engine.stop()
            return None
        case _:
            assert_never(call)
