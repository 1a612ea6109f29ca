"""Declared sample streams: which columns a stream has, in which units.

A stream (``emg``, ``features``, ``state``, or any other declared one) is a
table of float64 columns sampled at common timestamps ``t_s`` (seconds on the
session clock). The runtime passes ``{column: array}`` for a batch of rows; the
schema fixes the column order on disk and carries units into every export.
Integer-valued signals (trial index, phase code) are stored as float64 too,
which represents them exactly up to 2**53.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable
from dataclasses import dataclass

from server.storage._errors import StorageSchemaError
from server.storage._paths import validate_stream_name

# The chunk tables' index names (``TableSpec.ddl``: "<table>_ix<i>").
_INDEX_NAME = re.compile(r".*_ix[0-9]+")
# Names a stream may not take: they are the session database's other tables.
RESERVED_TABLES = frozenset(
    {
        "meta",
        "protocol",
        "source",
        "connection_events",
        "events",
        "trials",
        "models",
        "answers",
        "blocks",
        "streams",
    }
)


@dataclass(frozen=True, slots=True)
class ColumnSpec:
    """One column: its name, unit (``"1"`` for dimensionless) and meaning."""

    name: str
    unit: str
    description: str = ""


@dataclass(frozen=True, slots=True)
class StreamSchema:
    """A stream's columns (besides ``t_s``), its nominal rate and a description.

    ``fs_hz`` is the nominal sampling rate in Hz (``None`` if irregular); the
    stored timestamps are authoritative.
    """

    name: str
    columns: tuple[ColumnSpec, ...]
    fs_hz: float | None = None
    description: str = ""
    kind: str = "misc"  # emg | features | state | misc: how exports label it

    def __post_init__(self) -> None:
        validate_stream_name(self.name)
        if self.name in RESERVED_TABLES or self.name.startswith("sqlite"):
            raise StorageSchemaError(f"stream name {self.name!r} is reserved")
        if _INDEX_NAME.fullmatch(self.name):
            # Tables and indexes share SQLite's namespace: "state_ix0" is the state
            # table's first index (TableSpec.ddl), and creating the session failed.
            raise StorageSchemaError(
                f"stream name {self.name!r} is reserved: names ending in _ix<digits> are"
                " the chunk tables' index names"
            )
        names = [c.name for c in self.columns]
        if not names:
            raise StorageSchemaError(f"stream {self.name!r}: no columns declared")
        for n in names:
            validate_stream_name(n)
        if "t_s" in names:
            raise StorageSchemaError(f"stream {self.name!r}: 't_s' is implicit, do not declare it")
        if len(set(names)) != len(names):
            raise StorageSchemaError(f"stream {self.name!r}: duplicate column names")
        if self.fs_hz is not None and not self.fs_hz > 0:
            raise StorageSchemaError(f"stream {self.name!r}: fs_hz must be > 0, got {self.fs_hz}")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.columns)

    @property
    def units(self) -> dict[str, str]:
        """``{column: unit}`` including ``t_s``."""
        return {"t_s": "s", **{c.name: c.unit for c in self.columns}}

    def to_json(self) -> str:
        return json.dumps(
            [{"name": c.name, "unit": c.unit, "description": c.description} for c in self.columns]
        )

    @classmethod
    def from_row(
        cls, name: str, columns_json: str, fs_hz: float | None, description: str, kind: str
    ) -> StreamSchema:
        cols = tuple(ColumnSpec(**c) for c in json.loads(columns_json))
        return cls(name, cols, fs_hz, description, kind)


def _cols(specs: Iterable[tuple[str, str, str]]) -> tuple[ColumnSpec, ...]:
    return tuple(ColumnSpec(n, u, d) for n, u, d in specs)


def emg_schema(n_channels: int = 8, *, unit: str = "a.u.", fs_hz: float = 200.0) -> StreamSchema:
    """Raw EMG: ``emg_0 .. emg_{n-1}`` in the source's unit (Myo: int8 counts, ``a.u.``)."""
    return StreamSchema(
        "emg",
        _cols((f"emg_{i}", unit, f"raw EMG channel {i}") for i in range(n_channels)),
        fs_hz,
        "raw EMG samples as delivered by the source, all channels",
        "emg",
    )


def features_schema(n_channels: int = 8, *, fs_hz: float = 25.0) -> StreamSchema:
    """Normalised RMS features ``rms_0 ..`` (dimensionless), one row per 40 ms step."""
    return StreamSchema(
        "features",
        _cols((f"rms_{i}", "1", f"normalised RMS of channel {i}") for i in range(n_channels)),
        fs_hz,
        "EMG features: band-pass, rectify, RMS (160 ms window, 40 ms step), normalised",
        "features",
    )


STATE_COLUMNS: tuple[ColumnSpec, ...] = _cols(
    (
        ("q_r_rad", "rad", "robot-model (intent) joint angle, + = wrist flexion"),
        ("dq_r_rad_s", "rad/s", "robot-model joint velocity"),
        ("q_f_rad", "rad", "plant joint angle (the cursor)"),
        ("dq_f_rad_s", "rad/s", "plant joint velocity"),
        ("tau_r_nm", "N.m", "net MTU torque on the robot model"),
        ("tau_f_nm", "N.m", "controller torque on the plant"),
        ("tau_ext_nm", "N.m", "external (force-field) torque on the plant"),
        ("k_nm_rad", "N.m/rad", "joint stiffness from the MTUs"),
        ("d_nm_s_rad", "N.m.s/rad", "joint damping from the MTUs"),
        ("a_flex", "1", "activation of the flexor MTU"),
        ("a_ext", "1", "activation of the extensor MTU"),
        ("u_flex", "1", "neural excitation of the flexor MTU"),
        ("u_ext", "1", "neural excitation of the extensor MTU"),
        ("target_rad", "rad", "target centre (NaN when no target)"),
        ("target_width_rad", "rad", "target width W (NaN when no target)"),
        ("in_target", "1", "1 if the cursor is inside the target, else 0"),
        ("block_index", "1", "protocol block index (-1 outside blocks)"),
        ("trial_index", "1", "trial index within the block (-1 between trials)"),
        ("phase", "1", "task phase code (task state machine)"),
        ("tick_compute_s", "s", "compute time of this loop tick"),
    )
)


def state_schema(*, fs_hz: float = 1000.0) -> StreamSchema:
    """The loop state at loop rate: every signal the measures and figures need."""
    return StreamSchema("state", STATE_COLUMNS, fs_hz, "loop state, one row per tick", "state")


def default_streams() -> tuple[StreamSchema, ...]:
    """EMG (8 ch, 200 Hz), features (8 ch, 25 Hz) and the 1 kHz loop state."""
    return (emg_schema(), features_schema(), state_schema())
