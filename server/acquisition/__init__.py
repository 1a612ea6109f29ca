"""EMG acquisition sources behind one interface (``EmgSource``).

Sources: ``SyntheticSource`` (drive profiles through ``synthesize_emg``),
``KeyboardMouseSource`` (virtual EMG from browser messages), ``LslSource``
(pylsl inlet), ``ReplaySource`` (CSV/XDF recordings), ``MyoSource`` (pyomyo,
optional extra). See docs/acquisition.md.
"""

from ._files import EmgFileError, EmgRecording, load_emg_csv, read_emg_csv, read_emg_xdf
from ._source import (
    Clock,
    ConnectionEvent,
    ConnectionState,
    EmgChunk,
    EmgSource,
    SampleSchedule,
    SourceError,
    SourceStateError,
    default_channel_names,
)
from ._synth_kernel import N_C as TICK_EMG_N_C
from ._synth_kernel import N_F as TICK_EMG_N_F
from ._synth_kernel import tick_emg_into, tick_emg_out, tick_emg_pending, tick_emg_set_pending
from ._synth_stream import TickEmgSynth
from .keyboard import (
    KeyboardMouseConfig,
    KeyboardMouseSource,
    VirtualEmgInput,
    VirtualEmgInputError,
    parse_virtual_emg,
    virtual_drives,
)
from .lsl import LslSource
from .myo import MyoSource, MyoUnavailableError
from .replay import ReplaySource
from .synthetic import (
    SyntheticEmgConfig,
    SyntheticSource,
    SynthState,
    crosstalk_matrix,
    expected_rms,
    synthesize_emg,
    synthesize_emg_stream,
)

__all__ = [
    "TICK_EMG_N_C",
    "TICK_EMG_N_F",
    "Clock",
    "ConnectionEvent",
    "ConnectionState",
    "EmgChunk",
    "EmgFileError",
    "EmgRecording",
    "EmgSource",
    "KeyboardMouseConfig",
    "KeyboardMouseSource",
    "LslSource",
    "MyoSource",
    "MyoUnavailableError",
    "ReplaySource",
    "SampleSchedule",
    "SourceError",
    "SourceStateError",
    "SynthState",
    "SyntheticEmgConfig",
    "SyntheticSource",
    "TickEmgSynth",
    "VirtualEmgInput",
    "VirtualEmgInputError",
    "crosstalk_matrix",
    "default_channel_names",
    "expected_rms",
    "load_emg_csv",
    "parse_virtual_emg",
    "read_emg_csv",
    "read_emg_xdf",
    "synthesize_emg",
    "synthesize_emg_stream",
    "tick_emg_into",
    "tick_emg_out",
    "tick_emg_pending",
    "tick_emg_set_pending",
    "virtual_drives",
]
