"""Fixed-rate loop runner with absolute deadlines.

Deadline k is ``t0 + k*T`` (computed by multiplication, never by accumulation,
so there is no drift). Each iteration sleeps until its deadline, runs the tick and
records the tick's compute time and its lateness (wake-up time minus deadline).

If the loop falls behind (a slow tick or a late wake-up) by more than a period, the
deadlines already past are *skipped* and counted as missed, and the next tick is told
how many periods elapsed (``TickInfo.periods``) so the simulation can catch up in
fixed 1 ms steps and stay locked to wall time. An exception in the tick is counted,
handed to ``on_error`` and the loop continues.
"""

from __future__ import annotations

import logging
import math
import os
import sys
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from server.runtime._clock import Clock
from server.runtime._stats import Histogram, LoopStats

_log = logging.getLogger(__name__)

# Python hands the GIL to a waiting thread only every `switch interval` (5 ms by
# default): a busy API thread could then delay a woken loop thread by up to 5 ms.
# 0.5 ms bounds that delay well inside the 2 ms jitter budget (measured, docs/runtime.md).
DEFAULT_SWITCH_INTERVAL_S = 0.0005


@dataclass(slots=True)
class TickInfo:
    """What the tick function learns about its tick (read it, never change it).

    index: deadline index k (t = t0 + k*T); deadline_s: that deadline on the clock;
    now_s: wake-up time; periods: deadlines elapsed since the previous tick (1 when on
    time, >1 after missed deadlines, the caller catches up by that many periods).

    Not frozen: the loop makes one per tick, and a frozen dataclass's construction
    (``object.__setattr__`` per field) cost about twice as much. A named tuple would
    shadow ``tuple.index`` with the field ``index``.
    """

    index: int
    deadline_s: float
    now_s: float
    periods: int


@dataclass(frozen=True, slots=True)
class Overrun:
    """One tick that ended after the next deadline (kept in a short ring buffer)."""

    index: int
    compute_s: float
    lateness_s: float
    skipped: int


class LoopRunner:
    """Run ``tick_fn(TickInfo)`` at ``rate_hz`` on ``clock``.

    ``run(n_ticks)`` runs in the calling thread (tests with a FakeClock);
    ``start()``/``stop()`` run it in a dedicated daemon thread.
    ``on_error(exc, info)`` is called (in the loop thread) for every exception raised by
    the tick; an exception raised by ``on_error`` itself is logged and ignored.
    """

    def __init__(
        self,
        rate_hz: float,
        tick_fn: Callable[[TickInfo], None],
        clock: Clock,
        on_error: Callable[[BaseException, TickInfo], None] | None = None,
        name: str = "impedance-loop",
    ) -> None:
        if not (0.0 < rate_hz <= 10_000.0):
            raise ValueError(f"LoopRunner: rate_hz must be in (0, 10000], got {rate_hz}")
        self.rate_hz = float(rate_hz)
        self.period_s = 1.0 / self.rate_hz
        self._tick_fn = tick_fn
        self._clock = clock
        self._on_error = on_error
        self._name = name
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.compute = Histogram()
        self.lateness = Histogram()
        self.ticks = 0
        self.missed_deadlines = 0
        self.overruns = 0
        self.tick_errors = 0
        self.recent_overruns: deque[Overrun] = deque(maxlen=64)
        # (wake-up time, lateness s, deadlines skipped) of the latest late wake-ups
        self.recent_misses: deque[tuple[float, float, int]] = deque(maxlen=64)
        self.t0_s: float | None = None
        self._next_k = 0
        self.realtime: str | None = None  # why real-time scheduling is or is not in use

    # -- running ---------------------------------------------------------------

    def run(self, n_ticks: int | None = None) -> None:
        """Run ticks until ``stop()`` or until ``n_ticks`` ticks ran (calling thread)."""
        clock, T = self._clock, self.period_s
        if self.t0_s is None:
            self.t0_s = clock.now()
        t0 = self.t0_s
        k = self._next_k
        prev = k - 1
        done = 0
        # Bound once: the loop looks them up every tick otherwise (reset_stats clears the
        # histograms in place, so the bound methods stay theirs).
        stopped, sleep_until, clock_now = self._stop.is_set, clock.sleep_until, clock.now
        add_compute, add_lateness = self.compute.add, self.lateness.add
        half_T = 0.5 * T
        limit = math.inf if n_ticks is None else n_ticks
        deadline = t0 + k * T
        while done < limit and not stopped():
            sleep_until(deadline)
            now = clock_now()
            lateness = now - deadline
            if lateness < half_T:
                # Woken within half a period: no deadline was skipped (the formula below
                # gives k too; see skipped_to and its test).
                info = TickInfo(k, deadline, now, k - prev)
                j = k
            else:
                # Deadlines that passed entirely while we slept too long are skipped.
                j = skipped_to(k, now, t0, T)
                if j > k:
                    self.missed_deadlines += j - k
                    self.recent_misses.append((now, lateness, j - k))
                info = TickInfo(j, t0 + j * T, now, j - prev)
            try:
                self._tick_fn(info)
            except Exception as exc:  # a faulty tick never stops the loop
                self.tick_errors += 1
                self._report(exc, info)
            end = clock_now()
            compute = end - now
            add_compute(compute)
            add_lateness(lateness)
            self.ticks += 1
            done += 1
            # The next deadline, t0 + k*T for the next k: computed once, for the overrun
            # test and the next iteration.
            k = j + 1
            deadline = t0 + k * T
            if end > deadline:
                self.overruns += 1
                skipped = max(0, math.floor((end - t0) / T + 1e-9) - k)
                self.recent_overruns.append(Overrun(j, compute, lateness, skipped))
            prev = j
        self._next_k = k

    def _report(self, exc: BaseException, info: TickInfo) -> None:
        if self._on_error is None:
            _log.exception("loop tick %d raised", info.index, exc_info=exc)
            return
        try:
            self._on_error(exc, info)
        except Exception:
            _log.exception("loop on_error raised while handling tick %d", info.index)

    def start(
        self,
        switch_interval_s: float | None = DEFAULT_SWITCH_INTERVAL_S,
        realtime_priority: int | None = None,
    ) -> None:
        """Run the loop in a dedicated daemon thread. Sets the interpreter's GIL switch
        interval (process-wide) to ``switch_interval_s`` unless it is None. With
        ``realtime_priority`` (1-99) the loop thread asks Linux for SCHED_FIFO at that
        priority (needs CAP_SYS_NICE; ``self.realtime`` says whether it was granted).
        Linux's RT throttling (sched_rt_runtime_us) still leaves the rest of the system
        5 % of each second should a tick ever spin."""
        if self._thread is not None and self._thread.is_alive():
            return
        if switch_interval_s is not None:
            sys.setswitchinterval(switch_interval_s)
        self._stop.clear()

        def body() -> None:
            if realtime_priority is not None:
                self.realtime = try_realtime(realtime_priority)
                if not self.realtime.startswith("SCHED_FIFO"):
                    _log.warning(
                        "the loop thread did not get real-time scheduling (%s): on a loaded"
                        " machine it may miss deadlines; run as root, give the interpreter"
                        " CAP_SYS_NICE or an rtprio limit (ulimit -r), or set"
                        " realtime_priority to None to silence this",
                        self.realtime,
                    )
            self.run()

        self._thread = threading.Thread(target=body, name=self._name, daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 5.0) -> None:
        """Ask the loop to stop after the current tick and wait for its thread."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout_s)
        self._thread = None

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    # -- statistics -----------------------------------------------------------

    def stats(self) -> LoopStats:
        c, lt = self.compute, self.lateness
        return LoopStats(
            ticks=self.ticks,
            missed_deadlines=self.missed_deadlines,
            overruns=self.overruns,
            tick_errors=self.tick_errors,
            compute_p50_s=c.percentile(50),
            compute_p99_s=c.percentile(99),
            compute_max_s=c.peak_s,
            lateness_p50_s=lt.percentile(50),
            lateness_p99_s=lt.percentile(99),
            lateness_max_s=lt.peak_s,
        )

    def reset_stats(self) -> None:
        """Clear counters and histograms (e.g. after a warm-up)."""
        self.compute.reset()
        self.lateness.reset()
        self.ticks = self.missed_deadlines = self.overruns = self.tick_errors = 0
        self.recent_overruns.clear()
        self.recent_misses.clear()


def skipped_to(k: int, now_s: float, t0_s: float, period_s: float) -> int:
    """The deadline index a tick woken at ``now_s`` runs as: ``k``, or the last deadline
    already passed when the wake-up was more than a period late (those between are
    skipped). A wake-up less than half a period late always gives ``k``: the loop then
    skips this call (the rounding of ``now_s - t0_s`` is far below half a period)."""
    return max(k, math.floor((now_s - t0_s) / period_s + 1e-9))


def try_realtime(priority: int) -> str:
    """SCHED_FIFO for the calling thread (and the threads it starts later); returns what
    happened, for the record. Where that is refused, the thread asks for nice -10 (a
    smaller advantage that some systems grant through RLIMIT_NICE)."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
    except (AttributeError, OSError) as exc:
        fifo_error = exc
    else:
        return f"SCHED_FIFO priority {priority}"
    try:
        os.setpriority(os.PRIO_PROCESS, 0, -10)  # on Linux: the calling thread
    except (AttributeError, OSError):
        return f"not granted: {fifo_error}; normal scheduling"
    return f"not granted: {fifo_error}; nice -10 instead"
