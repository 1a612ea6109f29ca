"""The EMG source interface shared by every device, file and simulator.

A source is started, then polled: ``read()`` never blocks and returns every
sample available now (possibly none) with its timestamps. Sources that create
samples in time (synthetic, keyboard/mouse, real-time replay) take an injectable
``clock`` (monotonic seconds) and return the samples due up to ``clock()``, so
tests drive them with a fake clock. Every connection event is kept until
``drain_events()`` and, with ``describe()``, is what the session records.

Event kinds: ``connecting``, ``connected``, ``lost``, ``reconnected``,
``ended`` (a file or drive profile ran out), ``stopped``, ``error``.
"""

from __future__ import annotations

import abc
import enum
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

Clock = Callable[[], float]
_set = object.__setattr__  # how a frozen dataclass sets its fields


class SourceError(OSError):
    """A source could not be opened or failed; the message names the device or file."""


class SourceStateError(RuntimeError):
    """A source method was called in a state that does not allow it (e.g. read before start)."""


@dataclass(frozen=True, slots=True)
class EmgChunk:
    """``t_s`` (n,) sample times [s] (the source's time base, see its ``describe``),
    ``samples`` (n, c) float64 raw values in the device's units (Myo: int8 counts)."""

    t_s: np.ndarray
    samples: np.ndarray

    def __post_init__(self) -> None:
        if self.samples.ndim != 2 or self.t_s.shape != (self.samples.shape[0],):
            raise ValueError(
                f"EmgChunk: need t_s (n,) and samples (n, c), got {self.t_s.shape} "
                f"and {self.samples.shape}"
            )

    @classmethod
    def trusted(cls, t_s: np.ndarray, samples: np.ndarray) -> EmgChunk:
        """A chunk of arrays its maker guarantees to be (n,) and (n, c) float64 (a
        compiled read's own outputs): the shape check of ``__post_init__`` skipped."""
        chunk = object.__new__(cls)
        _set(chunk, "t_s", t_s)
        _set(chunk, "samples", samples)
        return chunk

    @classmethod
    def empty(cls, n_channels: int) -> EmgChunk:
        return cls(np.zeros(0), np.zeros((0, n_channels)))

    @property
    def n_samples(self) -> int:
        return int(self.samples.shape[0])

    def __len__(self) -> int:
        return self.n_samples


class ConnectionState(enum.Enum):
    """Where a source is in its life: idle -> connecting -> streaming <-> lost -> stopped."""

    IDLE = "idle"
    CONNECTING = "connecting"
    STREAMING = "streaming"
    LOST = "lost"
    STOPPED = "stopped"


@dataclass(frozen=True, slots=True)
class ConnectionEvent:
    """A connection event: ``t_s`` on the source's clock, ``kind`` (see module doc), ``detail``."""

    t_s: float
    kind: str
    detail: str = ""

    def to_dict(self) -> dict:
        return {"t_s": self.t_s, "kind": self.kind, "detail": self.detail}


class EmgSource(abc.ABC):
    """Base of every EMG source; subclasses implement the abstract members.

    The base keeps the connection state and the event log; ``_transition``
    changes the state and records an event stamped with ``clock()``.
    """

    def __init__(self, clock: Clock | None = None) -> None:
        self._clock: Clock = clock if clock is not None else time.monotonic
        self._state = ConnectionState.IDLE
        self._events: list[ConnectionEvent] = []

    # --- description -------------------------------------------------------
    @property
    @abc.abstractmethod
    def fs_hz(self) -> float:
        """Sampling rate [Hz]."""

    @property
    @abc.abstractmethod
    def n_channels(self) -> int:
        """Number of channels."""

    @property
    @abc.abstractmethod
    def channel_names(self) -> tuple[str, ...]:
        """One name per channel."""

    @abc.abstractmethod
    def describe(self) -> dict:
        """JSON-able kind and settings of the source, to be recorded with the session."""

    # --- life cycle --------------------------------------------------------
    @property
    def state(self) -> ConnectionState:
        return self._state

    @abc.abstractmethod
    def start(self) -> None:
        """Open the device/file/stream; afterwards ``read`` delivers samples."""

    @abc.abstractmethod
    def read(self) -> EmgChunk:
        """Every sample available now (non-blocking; possibly empty)."""

    @abc.abstractmethod
    def stop(self) -> None:
        """Close; idempotent. ``read`` afterwards returns empty chunks."""

    def drain_events(self) -> list[ConnectionEvent]:
        """Connection events since the last call, oldest first."""
        events, self._events = self._events, []
        return events

    def __enter__(self) -> EmgSource:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- helpers for subclasses -------------------------------------------
    def _event(self, kind: str, detail: str = "") -> None:
        self._events.append(ConnectionEvent(float(self._clock()), kind, detail))

    def _transition(self, state: ConnectionState, kind: str, detail: str = "") -> None:
        self._state = state
        self._event(kind, detail)

    def _require_started(self) -> None:
        if self._state is ConnectionState.IDLE:
            raise SourceStateError(f"{type(self).__name__}.read: call start() first")

    def _empty(self) -> EmgChunk:
        return EmgChunk.empty(self.n_channels)


def default_channel_names(n_channels: int) -> tuple[str, ...]:
    """``ch1 .. chN`` (1-based, as printed on the Myo armband)."""
    return tuple(f"ch{i + 1}" for i in range(n_channels))


class SampleSchedule:
    """Which samples of a regularly sampled stream are due at a clock time.

    Sample i is due at ``t0_s + i / fs_hz``; ``take(now)`` returns the indices
    due up to ``now`` that were not yet taken. A tiny tolerance absorbs the
    rounding of ``(now - t0) * fs``.
    """

    __slots__ = ("fs_hz", "n_taken", "t0_s")

    def __init__(self, fs_hz: float, t0_s: float) -> None:
        self.fs_hz = float(fs_hz)
        self.t0_s = float(t0_s)
        self.n_taken = 0

    def n_due(self, now_s: float) -> int:
        if now_s < self.t0_s:
            return 0
        return int(np.floor((now_s - self.t0_s) * self.fs_hz + 1e-9)) + 1

    def take(self, now_s: float) -> np.ndarray:
        n = self.n_due(now_s)
        idx = np.arange(self.n_taken, max(n, self.n_taken), dtype=np.int64)
        self.n_taken = max(n, self.n_taken)
        return idx

    def times(self, idx: np.ndarray) -> np.ndarray:
        return self.t0_s + idx / self.fs_hz
