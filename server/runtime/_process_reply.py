"""The parent's end of the engine process's pipe: waiting for one reply and raising
an error the engine reported as the exception its callers already handle.

The child (``server.runtime._engine_child``) answers every call with ``("ok", value)``
or ``("error", kind, message)``; ``kind`` is the exception's class name.
"""

from __future__ import annotations

from typing import Any

from server.runtime._activity import QuestionnaireClosedError
from server.storage import DuplicateAnswerError

CALL_TIMEOUT_S = 60.0

__all__ = ["CALL_TIMEOUT_S", "EngineProcessError", "read_reply"]


class EngineProcessError(RuntimeError):
    """The engine process is not running or did not answer."""


def read_reply(conn: Any, timeout_s: float = CALL_TIMEOUT_S) -> Any:
    """The value of the next reply on ``conn`` (a ``Connection``), waiting at most
    ``timeout_s``; a reported error is raised (``EngineProcessError`` when the process
    is gone, silent or failed in a way no caller handles)."""
    try:
        if not conn.poll(timeout_s):
            raise EngineProcessError(f"the engine process did not answer within {timeout_s} s")
        status, *rest = conn.recv()
    except (EOFError, OSError) as exc:
        raise EngineProcessError(f"the engine process is gone: {exc!r}") from None
    if status == "ok":
        return rest[0]
    kind, message = rest
    if kind == "DuplicateAnswerError":  # the API tells the participant "already recorded"
        raise DuplicateAnswerError(message)
    if kind == "QuestionnaireClosedError":  # skipped a moment before the answers came
        raise QuestionnaireClosedError(message)
    if kind in ("ValueError", "ValidationError", "VirtualEmgInputError"):
        raise ValueError(message)
    if kind in ("OSError", "FileNotFoundError", "PermissionError"):
        raise OSError(message)
    raise EngineProcessError(f"{kind}: {message}")
