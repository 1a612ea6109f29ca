"""Runtime: clocks, the fixed-rate loop runner, the session runner and the engine.

Public API::

    Clock, MonotonicClock, FakeClock          # server.runtime._clock
    Publisher, NullPublisher, Scene, Trainer  # server.runtime.ports
    Command, CommandResult, Role, ALLOWED_COMMANDS, parse_command, is_allowed
    Engine, EngineConfig                      # server.runtime.engine, ._config
    EngineProcess                             # the Engine in a child process (no shared GIL)
"""

from server.runtime._activity import QuestionnaireClosedError
from server.runtime._clock import Clock, FakeClock, MonotonicClock
from server.runtime._config import EngineConfig
from server.runtime._worker import ProcessTrainer, TrainingCancelledError
from server.runtime.commands import (
    ALLOWED_COMMANDS,
    COMMAND_TYPES,
    Command,
    CommandResult,
    Role,
    is_allowed,
    parse_command,
)
from server.runtime.engine import Engine
from server.runtime.ports import TOPICS, NullPublisher, Publisher, Scene, Trainer
from server.runtime.process import EngineProcess, EngineProcessError

__all__ = [
    "ALLOWED_COMMANDS",
    "COMMAND_TYPES",
    "TOPICS",
    "Clock",
    "Command",
    "CommandResult",
    "Engine",
    "EngineConfig",
    "EngineProcess",
    "EngineProcessError",
    "FakeClock",
    "MonotonicClock",
    "NullPublisher",
    "ProcessTrainer",
    "Publisher",
    "QuestionnaireClosedError",
    "Role",
    "Scene",
    "Trainer",
    "TrainingCancelledError",
    "is_allowed",
    "parse_command",
]
