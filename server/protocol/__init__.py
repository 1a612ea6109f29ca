"""Protocol, questionnaire and MTU-bounds files: pydantic schemas and loaders.

Files live under ``protocols/`` (TOML). Every loader raises
:class:`ProtocolError` (a ValueError) whose lines name the file and the field
path, e.g. ``protocols/paper.toml: blocks[2].trials: must be > 0 (got 0)``.
See docs/protocols.md for every field and the choices made where the paper is
silent.
"""

from ._base import ProtocolError
from ._blocks import Block, BlockKind, ForceFieldSettings, QuestionnaireSchedule
from ._bounds import (
    GEOMETRY_REFERENCES,
    MTU_PARAMETER_NAMES,
    MtuBounds,
    MtuConstraints,
    ParameterBound,
    load_bounds,
)
from ._protocol import Protocol, load_protocol
from ._questionnaire import (
    FORM_ERROR_KEY,
    ChoiceOption,
    Questionnaire,
    QuestionnaireItem,
    load_questionnaire,
    validate_answers,
)
from ._setup import (
    Acquisition,
    Calibration,
    Channels,
    CoContraction,
    EmgSource,
    Method,
    Screen,
    SignalCheck,
    Target,
    TaskTiming,
)
from ._start import MtuStart, load_start
from ._training import (
    FEATURE_PERIOD_MS,
    LIVE_STEP_MS,
    Training,
    TrainingB,
    TrainingM,
    check_training_step_ms,
)

__all__ = [
    "FEATURE_PERIOD_MS",
    "FORM_ERROR_KEY",
    "GEOMETRY_REFERENCES",
    "LIVE_STEP_MS",
    "MTU_PARAMETER_NAMES",
    "Acquisition",
    "Block",
    "BlockKind",
    "Calibration",
    "Channels",
    "ChoiceOption",
    "CoContraction",
    "EmgSource",
    "ForceFieldSettings",
    "Method",
    "MtuBounds",
    "MtuConstraints",
    "MtuStart",
    "ParameterBound",
    "Protocol",
    "ProtocolError",
    "Questionnaire",
    "QuestionnaireItem",
    "QuestionnaireSchedule",
    "Screen",
    "SignalCheck",
    "Target",
    "TaskTiming",
    "Training",
    "TrainingB",
    "TrainingM",
    "check_training_step_ms",
    "load_bounds",
    "load_protocol",
    "load_questionnaire",
    "load_start",
    "validate_answers",
]
