"""Engine health for the dashboard: tick compute p99 and missed deadlines of the last minute.

The loop keeps cumulative counters and histograms (``LoopRunner``, ``_stats``). Once a
second a low-rate thread (never the loop: no extra work per tick) copies them; the
window is the difference between the newest copy and the one ``window_s`` older. So a
struggling minute shows even after hours of good ones, and a clinician sees a loaded
machine before the data suffer.

The payload (topic ``"health"``, and ``snapshot().health``) is the typed
``EngineHealth`` (``_payload_health``; SI units, staff only): state, level, the window's
ticks, tick p99, lateness p99, missed deadlines, overruns, errors, scheduling, CPUs,
engine mode, pid, whether it can be restarted, a one-line message and the budgets.

``level`` is decided here against DESIGN §5 (compute p99 < 1 ms, lateness p99 < 2 ms, no
missed deadline), so the page shows it without re-implementing the rule. An engine
process that died is reported by ``EngineProcess`` with ``state`` "down", level "bad".
"""

from __future__ import annotations

import math
import os
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from server.runtime._loop import LoopRunner
from server.runtime._payload_health import EngineHealth, HealthBudget
from server.runtime._stats import percentile_of_counts

BUDGET_TICK_P99_S = 1e-3
BUDGET_LATENESS_P99_S = 2e-3
HEALTH_PERIOD_S = 1.0
HEALTH_WINDOW_S = 60.0


@dataclass(frozen=True, slots=True)
class _Sample:
    t_s: float
    ticks: int
    missed: int
    overruns: int
    errors: int
    compute: np.ndarray
    lateness: np.ndarray


def _finite_or_none(x: float) -> float | None:
    return None if math.isnan(x) else float(x)


def _cpus() -> list[int]:
    try:
        return sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not Linux
        return []


class HealthWindow:
    """Windowed loop figures from periodic copies of ``loop``'s cumulative statistics."""

    def __init__(self, loop: LoopRunner, window_s: float = HEALTH_WINDOW_S) -> None:
        if not window_s > 0:
            raise ValueError(f"window_s: must be > 0, got {window_s}")
        self.loop = loop
        self.window_s = float(window_s)
        self._samples: deque[_Sample] = deque()
        self._lock = threading.Lock()
        self.latest: EngineHealth | None = None

    def _take(self, now_s: float) -> _Sample:
        lp = self.loop
        return _Sample(
            now_s, lp.ticks, lp.missed_deadlines, lp.overruns, lp.tick_errors,
            lp.compute.counts(), lp.lateness.counts(),
        )  # fmt: skip

    def _zero(self, like: _Sample, t_s: float) -> _Sample:
        return _Sample(t_s, 0, 0, 0, 0, np.zeros_like(like.compute), np.zeros_like(like.lateness))

    def sample(self, now_s: float) -> EngineHealth:
        """Copy the loop's statistics at ``now_s`` (loop clock) and return the payload."""
        with self._lock:
            new = self._take(now_s)
            samples = self._samples
            if samples and new.ticks < samples[-1].ticks:  # statistics were reset
                samples.clear()
            if not samples:
                t0 = self.loop.t0_s if self.loop.t0_s is not None else now_s
                samples.append(self._zero(new, min(t0, now_s)))
            samples.append(new)
            while len(samples) > 2 and samples[1].t_s <= now_s - self.window_s:
                samples.popleft()
            base = samples[0]
            self.latest = self._payload(base, new)
            return self.latest

    def _payload(self, base: _Sample, new: _Sample) -> EngineHealth:
        bin_s = self.loop.compute.bin_s
        tick_p99 = percentile_of_counts(new.compute - base.compute, 99.0, bin_s)
        late_p99 = percentile_of_counts(new.lateness - base.lateness, 99.0, bin_s)
        missed = new.missed - base.missed
        window = new.t_s - base.t_s
        ok = (
            missed == 0
            and not tick_p99 >= BUDGET_TICK_P99_S
            and not late_p99 >= BUDGET_LATENESS_P99_S
        )
        p99_text = "—" if math.isnan(tick_p99) else f"{tick_p99 * 1e3:.2f} ms"
        return EngineHealth(
            state="running" if self.loop.running else "stopped",
            level="ok" if ok else "warn",
            t_s=new.t_s,
            window_s=window,
            ticks=new.ticks - base.ticks,
            tick_p99_s=_finite_or_none(tick_p99),
            lateness_p99_s=_finite_or_none(late_p99),
            missed_deadlines=missed,
            overruns=new.overruns - base.overruns,
            tick_errors=new.errors - base.errors,
            scheduling=self.loop.realtime or "normal",
            cpus=_cpus(),
            engine_mode="inline",
            pid=os.getpid(),
            can_restart=False,
            message=f"tick p99 {p99_text}, {missed} missed deadlines in {window:.0f} s",
            budget=HealthBudget(
                tick_p99_s=BUDGET_TICK_P99_S,
                lateness_p99_s=BUDGET_LATENESS_P99_S,
                missed_deadlines=0,
            ),
        )


class HealthReporter:
    """A thread that samples ``window`` every ``period_s`` and offers the payload on the
    ``"health"`` topic (through the publish pump: it never waits for a client)."""

    def __init__(
        self,
        window: HealthWindow,
        now: Callable[[], float],
        offer: Callable[[str, EngineHealth], None],
        period_s: float = HEALTH_PERIOD_S,
    ) -> None:
        self.window = window
        self._now = now
        self._offer = offer
        self.period_s = float(period_s)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        if self._thread is not None and self._thread.is_alive():
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="impedance-health", daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 2.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
        self._thread = None

    def _run(self) -> None:
        while not self._stop.wait(self.period_s):
            self._offer("health", self.window.sample(self._now()))
