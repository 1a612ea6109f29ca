"""Clocks: the loop's only notion of time, injectable so tests never sleep."""

from __future__ import annotations

import threading
import time
from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Clock(Protocol):
    """Monotonic time in seconds and a way to wait until an absolute time."""

    def now(self) -> float: ...

    def sleep_until(self, t_s: float) -> None: ...


class MonotonicClock:
    """``time.perf_counter`` with a hybrid sleep: OS sleep until ~``spin_s`` before
    the deadline, then a short busy-wait (Linux timer slack is ~50 µs, but a thread
    woken by ``time.sleep`` can be late by a scheduler tick under load; the spin keeps
    the wake-up within tens of microseconds at the cost of a little CPU).
    """

    def __init__(self, spin_s: float = 200e-6) -> None:
        self.spin_s = float(spin_s)

    def now(self) -> float:
        return time.perf_counter()

    def sleep_until(self, t_s: float) -> None:
        remaining = t_s - time.perf_counter()
        if remaining > self.spin_s:
            time.sleep(remaining - self.spin_s)
        while time.perf_counter() < t_s:
            pass


class FakeClock:
    """A clock for tests: ``sleep_until`` jumps time forward instantly.

    ``advance(dt_s)`` moves time (e.g. inside a tick to simulate compute time).
    ``jitter_s`` > 0 makes every wake-up late by a uniform random amount in
    [0, jitter_s) (seeded), to exercise the lateness accounting.
    Thread-safe: ``advance`` and ``sleep_until`` update under a lock; ``now`` reads the
    one float attribute without it (a single attribute read is atomic in CPython and
    sees either the old or the new time, as a locked read would). The loop calls it
    several times per tick.
    """

    def __init__(self, t0_s: float = 0.0, jitter_s: float = 0.0, seed: int = 0) -> None:
        self._t = float(t0_s)
        self._jitter_s = float(jitter_s)
        self._rng = np.random.default_rng(seed)
        self._lock = threading.Lock()

    def now(self) -> float:
        return self._t

    def advance(self, dt_s: float) -> None:
        if dt_s < 0:
            raise ValueError(f"FakeClock.advance: dt_s must be >= 0, got {dt_s}")
        with self._lock:
            self._t += dt_s

    def sleep_until(self, t_s: float) -> None:
        if self._jitter_s > 0:
            with self._lock:
                late = float(self._rng.uniform(0.0, self._jitter_s))
                self._t = max(self._t, t_s + late)
            return
        t = t_s + 0.0  # what max(now, t_s + 0.0) stored before: a float, -0.0 as 0.0
        with self._lock:
            if t > self._t:
                self._t = t
