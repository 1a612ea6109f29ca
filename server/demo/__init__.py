"""The in-silico study (``impedance-lab demo``): virtual participants through the server.

For N able-bodied virtual participants and one amputee-like one: synthesise the
training data, train M and B, run the free-space and force-field blocks through the
server's engine on a fake clock (as fast as the CPU allows), store each session as it
runs, then analyse them all (``server.analysis``). See docs/analysis.md.

- :class:`DemoConfig`, :func:`participant_specs` -- the settings and the participants;
- :func:`run_demo` -- the whole study; :func:`run_participant` -- one participant;
- :func:`demo_protocol` -- the paper's protocol reduced to the study's blocks (the
  able-bodied participants'); :func:`amputee_protocol` -- the same with the paper's
  changes for its amputee; :func:`demo_protocols` -- both, by file name;
- :class:`HeadlessEngine`, :func:`controller_from_model` -- the engine's seams;
- :class:`Sweep`, :func:`run_sweep` -- the study over a grid of settings
  (``impedance-lab sweep``); :func:`check_key` -- protocol settings by dotted key.
"""

from ._config import (
    AMPUTEE_PROTOCOL_FILE,
    DEFAULT_EVALUATIONS,
    DEFAULT_FIELD_PERCENT,
    DEFAULT_PX_PER_DEG,
    DEFAULT_TICK_HZ,
    PROTOCOL_FILE,
    DemoConfig,
    ParticipantSpec,
    participant_specs,
)
from ._engine import DemoRunError, HeadlessEngine, controller_from_model
from ._keys import UnknownKeyError, apply_overrides, check_key
from ._participant import DemoPaths, ParticipantOutcome, run_participant
from ._progress import ProgressPrinter
from ._protocol import (
    DemoSettingsError,
    amputee_protocol,
    demo_protocol,
    demo_protocols,
    study_blocks,
    write_protocol,
)
from ._run import DemoResult, run_demo
from ._sweep import (
    DEMO_KEYS,
    PointResult,
    Sweep,
    SweepPoint,
    SweepResult,
    parse_setting,
    run_sweep,
    validate_sweep,
)

__all__ = [
    "AMPUTEE_PROTOCOL_FILE",
    "DEFAULT_EVALUATIONS",
    "DEFAULT_FIELD_PERCENT",
    "DEFAULT_PX_PER_DEG",
    "DEFAULT_TICK_HZ",
    "DEMO_KEYS",
    "PROTOCOL_FILE",
    "DemoConfig",
    "DemoPaths",
    "DemoResult",
    "DemoRunError",
    "DemoSettingsError",
    "HeadlessEngine",
    "ParticipantOutcome",
    "ParticipantSpec",
    "PointResult",
    "ProgressPrinter",
    "Sweep",
    "SweepPoint",
    "SweepResult",
    "UnknownKeyError",
    "amputee_protocol",
    "apply_overrides",
    "check_key",
    "controller_from_model",
    "demo_protocol",
    "demo_protocols",
    "parse_setting",
    "participant_specs",
    "run_demo",
    "run_participant",
    "run_sweep",
    "study_blocks",
    "validate_sweep",
    "write_protocol",
]
