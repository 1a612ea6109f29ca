"""Keyboard/mouse virtual EMG: a person without an armband drives every task.

Message (browser -> server, JSON)::

    {"type": "virtual_emg", "wrist": w, "cocontraction": c, "seq": n}

``wrist`` in [-1, 1] is the mouse position as the intended wrist angle,
normalised (positive = flexion); ``cocontraction`` in [0, 1] is a held key or
the wheel; ``seq`` counts messages (older or repeated ones are dropped and
counted). Mapping to the two drives (extensor = channel 4, flexor = channel 8)::

    flexor   = rest + (max_drive - rest) * (c + (1 - c) * max(w, 0))
    extensor = rest + (max_drive - rest) * (c + (1 - c) * max(-w, 0))

so the difference of the drives follows the wrist command, their common part
the co-contraction, and full co-contraction drives both to ``max_drive``. The
drives follow the latest message through a first-order lag ``tau_s`` and go
through ``synthesize_emg``: the channel 4/8 RMS envelopes follow them. If no
message arrives for ``timeout_s`` the drives fall back to rest (event ``lost``)
until messages resume (event ``reconnected``).
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator
from scipy import signal

from ._source import (
    Clock,
    ConnectionState,
    EmgChunk,
    EmgSource,
    SampleSchedule,
    default_channel_names,
)
from ._synth_model import SyntheticEmgConfig, SynthState, initial_synth_state, synthesize_emg_stream


class VirtualEmgInputError(ValueError):
    """A virtual_emg message was rejected; the message names the field."""


class VirtualEmgInput(BaseModel):
    """One keyboard/mouse update (see the module docstring)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    type: Literal["virtual_emg"] = "virtual_emg"
    wrist: Annotated[float, Field(ge=-1, le=1, allow_inf_nan=False)]
    cocontraction: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]
    seq: Annotated[int, Field(ge=0)]


def parse_virtual_emg(data: dict | str | bytes) -> VirtualEmgInput:
    """Validate a message (dict or JSON text); errors name the offending field."""
    try:
        if isinstance(data, str | bytes):
            return VirtualEmgInput.model_validate_json(data)
        return VirtualEmgInput.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(str(p) for p in err["loc"]) or "message"
        raise VirtualEmgInputError(f"virtual_emg.{field}: {err['msg']}") from None


class KeyboardMouseConfig(BaseModel):
    """Drive mapping and timing; ``emg`` the synthesiser (its first source column is
    the extensor, the second the flexor)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    emg: SyntheticEmgConfig = SyntheticEmgConfig()
    max_drive: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)] = 0.8
    rest_drive: Annotated[float, Field(ge=0, lt=1, allow_inf_nan=False)] = 0.02
    tau_s: Annotated[float, Field(ge=0, le=10, allow_inf_nan=False)] = 0.05
    timeout_s: Annotated[float, Field(gt=0, le=60, allow_inf_nan=False)] = 0.5

    @model_validator(mode="after")
    def _check(self) -> KeyboardMouseConfig:
        if self.emg.n_sources != 2:
            raise ValueError("emg.source_channels: keyboard/mouse needs exactly two sources")
        if self.rest_drive >= self.max_drive:
            raise ValueError("rest_drive: must be below max_drive")
        return self


def virtual_drives(wrist: float, cocontraction: float, config: KeyboardMouseConfig) -> np.ndarray:
    """Target drives (extensor, flexor) in [0, 1] for one message (module docstring)."""
    w, c = float(wrist), float(cocontraction)
    span = config.max_drive - config.rest_drive
    flex = config.rest_drive + span * (c + (1 - c) * max(w, 0.0))
    ext = config.rest_drive + span * (c + (1 - c) * max(-w, 0.0))
    return np.clip(np.array([ext, flex]), 0.0, 1.0)


class KeyboardMouseSource(EmgSource):
    """Virtual EMG from ``update(msg)`` calls, generated in time with ``clock``."""

    def __init__(
        self,
        config: KeyboardMouseConfig | None = None,
        *,
        seed: int = 0,
        clock: Clock | None = None,
    ) -> None:
        super().__init__(clock)
        self.config = config or KeyboardMouseConfig()
        self._seed = int(seed)
        self._rng = np.random.default_rng(self._seed)
        self._synth: SynthState | None = None
        self._schedule: SampleSchedule | None = None
        rest = self.config.rest_drive
        self._target = np.array([rest, rest])
        self._pending: list[tuple[float, np.ndarray]] = []  # (t_s, target) since last read
        self._last_msg_t: float | None = None
        self._gov_t: float | None = None  # time of the message governing the next sample
        self._last_seq = -1
        self._lag_zi = np.zeros((1, 2))
        fs, tau = self.config.emg.fs_hz, self.config.tau_s
        a = float(np.exp(-1.0 / (fs * tau))) if tau > 0 else 0.0
        self._lag_b, self._lag_a = np.array([1.0 - a]), np.array([1.0, -a])
        self._lag_zi = (a * self._target)[None, :]  # at rest
        self.n_messages = 0
        self.n_dropped = 0

    @property
    def fs_hz(self) -> float:
        return self.config.emg.fs_hz

    @property
    def n_channels(self) -> int:
        return self.config.emg.n_channels

    @property
    def channel_names(self) -> tuple[str, ...]:
        return default_channel_names(self.n_channels)

    def describe(self) -> dict:
        return {
            "kind": "keyboard",
            "config": self.config.model_dump(mode="json"),
            "seed": self._seed,
            "n_messages": self.n_messages,
            "n_dropped": self.n_dropped,
            "time_base": "source clock",
        }

    def start(self) -> None:
        if self._state is not ConnectionState.IDLE:
            return
        self._synth = initial_synth_state(self.config.emg, self._rng)
        self._schedule = SampleSchedule(self.fs_hz, self._clock())
        self._transition(ConnectionState.STREAMING, "connected", "keyboard/mouse")

    def update(self, msg: VirtualEmgInput | dict | str | bytes) -> bool:
        """Take one message; returns False when it was dropped as stale (old ``seq``)."""
        m = msg if isinstance(msg, VirtualEmgInput) else parse_virtual_emg(msg)
        if m.seq <= self._last_seq:
            self.n_dropped += 1
            return False
        self._last_seq = m.seq
        self.n_messages += 1
        now = float(self._clock())
        self._last_msg_t = now
        self._pending.append((now, virtual_drives(m.wrist, m.cocontraction, self.config)))
        return True

    def _targets(self, t: np.ndarray) -> np.ndarray:
        """Piecewise-constant target per sample time; rest where the governing message
        (the newest one at or before the sample) is older than ``timeout_s``."""
        out = np.repeat(self._target[None, :], t.size, axis=0)
        gov = np.full(t.size, -np.inf if self._gov_t is None else self._gov_t)
        for t_msg, target in self._pending:
            later = t >= t_msg
            out[later] = target
            gov[later] = t_msg
        if self._pending:
            self._target = self._pending[-1][1]
            self._gov_t = self._pending[-1][0]
        self._pending = []
        if self._gov_t is not None:
            out[t > gov + self.config.timeout_s] = self.config.rest_drive
        return out

    def read(self) -> EmgChunk:
        self._require_started()
        if self._state is ConnectionState.STOPPED:
            return self._empty()
        assert self._schedule is not None
        now = float(self._clock())
        msg_t = self._last_msg_t
        idx = self._schedule.take(now)
        t = self._schedule.times(idx)
        targets = self._targets(t)
        drives, self._lag_zi = signal.lfilter(
            self._lag_b, self._lag_a, targets, axis=0, zi=self._lag_zi
        )
        x, self._synth = synthesize_emg_stream(
            np.clip(drives, 0.0, 1.0), self.config.emg, self._rng, self._synth
        )
        if msg_t is not None:
            silent = now - msg_t > self.config.timeout_s
            if silent and self._state is ConnectionState.STREAMING:
                self._transition(
                    ConnectionState.LOST, "lost", f"no virtual_emg message for {now - msg_t:.3f} s"
                )
            elif not silent and self._state is ConnectionState.LOST:
                self._transition(ConnectionState.STREAMING, "reconnected", "messages resumed")
        return EmgChunk(t, x)

    def stop(self) -> None:
        if self._state is not ConnectionState.STOPPED:
            self._transition(ConnectionState.STOPPED, "stopped")
