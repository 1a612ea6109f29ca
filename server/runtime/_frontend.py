"""The EMG front end of a tick: read the source, clean, store raw, stream features.

Per tick ``poll(now_s)`` (inline), or on a reader thread every 5 ms with ``poll``
then only draining its queue (``start_thread``; the real-clock default, so the
device read and the feature filters do not count against the tick's budget):
1. ``source.read()`` (non-blocking); connection events are drained and reported;
2. sample times are mapped to the loop clock: sources that run on the engine's
   clock ("source clock" time base) map 1:1, others (LSL, non-real-time replay)
   with an offset fixed at their first samples;
3. raw samples go to the ``on_raw`` sink (storage, every sample as delivered);
4. the quality stage holds non-finite values and fills short gaps (never silent:
   its counts are in ``quality``), then the streaming band-pass/rectify/RMS;
5. the stall watchdog sees whether samples arrived.

A source with ``read_features`` (the virtual participant, on the engine's clock) does
1 and the clean-chunk part of 4 in one compiled call (``_read_fused``); the quality
stage's general path then runs only for a chunk that call refused.

The output (``FrontEndOutput``) carries the new RMS rows (raw units), their times,
the arrival time of the newest sample (for latency figures) and the latest measured
wrist angle, if the source provides one (``measured_angle`` on its chunks or on the
source: a float (flexion) or a pair (flexion, ulnar-radial deviation), rad).
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from server.acquisition import EmgChunk
from server.features import (
    FeatureConfig,
    FeatureState,
    LivePipeline,
    QualityConfig,
    QualityState,
)
from server.runtime._stats import Histogram
from server.runtime._watchdog import StallWatchdog

RawSink = Callable[[np.ndarray, np.ndarray], None]  # (t_loop_s (n,), samples (n, c))


# One source read, processed: (now_s, loop-clock times t (n,), raw samples (n, c),
# feature rows (k, c) at times (k,), the source's ConnectionEvent records); a plain
# tuple, built once per tick.
_Read = tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[Any]]


class FrontEndOutput(NamedTuple):
    """One poll: ``n_new`` raw samples; ``rows`` (k, c) raw RMS with ``row_t_s`` (k,)
    on the loop clock; ``arrival_s`` loop time of the read that delivered the newest
    sample (None if none yet); ``watchdog`` "stalled"/"recovered"/None.

    A named tuple (immutable, read by name): one per tick, cheaper to build than a
    frozen dataclass."""

    n_new: int
    rows: np.ndarray
    row_t_s: np.ndarray
    arrival_s: float | None
    last_sample_t_s: float | None
    watchdog: str | None


def _is_float_pair(value: Any) -> bool:
    """A tuple of two Python floats (fe, urd) [rad]: the virtual participant's angle."""
    return (
        type(value) is tuple
        and len(value) == 2
        and type(value[0]) is float
        and type(value[1]) is float
    )


def _angle_pair(value: Any) -> tuple[float, float] | None:
    """(fe, urd) [rad] from a float, a pair, or an array whose last row is used."""
    if value is None:
        return None
    if callable(value):
        value = value()
        if value is None:
            return None
    if _is_float_pair(value):  # what the array path gives for it
        return value  # type: ignore[no-any-return]
    arr = np.asarray(value, dtype=np.float64)
    if arr.size == 0:
        return None
    if arr.ndim == 0:
        return float(arr), math.nan
    last = arr[-1] if arr.ndim == 2 else arr
    if arr.ndim == 1 and arr.shape[0] != 2:  # a series of flexion angles
        return float(arr[-1]), math.nan
    return float(last[0]), float(last[1]) if last.shape[0] > 1 else math.nan


class EmgFrontEnd:
    """Source -> cleaned samples -> streaming RMS features, with a stall watchdog."""

    def __init__(
        self,
        source: Any,
        feature_config: FeatureConfig,
        *,
        on_raw: RawSink,
        on_connection: Callable[[Any], None],
        stall_timeout_s: float = 0.5,
        rails: tuple[float | None, float | None] = (-128.0, 127.0),
    ) -> None:
        self.source = source
        self.n_channels = int(source.n_channels)
        self.fs_hz = float(source.fs_hz)
        self.feature_config = feature_config
        qc = QualityConfig(fs_hz=self.fs_hz, rail_lo=rails[0], rail_hi=rails[1])
        # quality stage then streaming features, one compiled call per clean read
        # The source is only touched under this lock (the reader thread reads it, the
        # API thread feeds keyboard/mouse messages to it); the pipeline takes it too, so
        # that a fused read (_read_fused) takes one lock. Never held while calling the
        # pipeline's process, quality or features.
        self.source_lock = threading.Lock()
        self._pipeline = LivePipeline(
            QualityState.initial(qc, self.n_channels),
            FeatureState.initial(feature_config, self.n_channels),
            self.source_lock,
        )
        self._on_raw = on_raw
        self._on_connection = on_connection
        self.watchdog = StallWatchdog(timeout_s=stall_timeout_s)
        base = str(source.describe().get("time_base", ""))
        # Sample times on the engine's clock map 1:1 (else by an offset fixed at the start).
        self.same_clock = base.startswith("source clock")
        self._offset_s: float | None = 0.0 if self.same_clock else None
        self.arrival_s: float | None = None
        self.last_sample_t_s: float | None = None
        self.latest_rms = np.zeros(self.n_channels)
        self.measured_angle: tuple[float, float] | None = None
        self.samples_total = 0
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._queue: deque[_Read] = deque()
        self.read_errors = 0
        self.last_error = ""
        self.read_compute = Histogram()
        # A source whose read can run the pipeline's live step in its own compiled call
        # (the virtual participant: read_features) hands over trusted float64 arrays on
        # the engine's clock: _read_fused, the same numbers in fewer Python steps.
        self._fused = self.same_clock and callable(getattr(source, "read_features", None))

    @property
    def quality(self) -> QualityState:
        """The quality stage's state (its ``report``: the running counts)."""
        return self._pipeline.quality

    @property
    def features(self) -> FeatureState:
        """The streaming features' state (``n_seen``: samples filtered so far)."""
        return self._pipeline.features

    # ----- reading (inline on the loop thread, or on the reader thread) ------------------

    def _read_fused(self, now_s: float) -> _Read:
        """``_read_once`` for a source with ``read_features`` (see ``__init__``): the
        read and the features in one compiled call, the general path only for a chunk
        the fast path refuses."""
        source = self.source
        pipe = self._pipeline
        with self.source_lock:  # also the pipeline's lock (__init__)
            t, samples, k = source.read_features(pipe.fast_args)
            if k > 0:
                rows, times = pipe.rows_of(k)
            else:
                rows, times = _EMPTY_ROWS, _EMPTY_T
            events = source.drain_events()
        n = samples.shape[0]
        if n:
            if k < 0:  # not run, or refused with nothing touched: the general path
                rows, times = pipe.process(t, samples)
                if not rows.shape[0]:
                    rows, times = _EMPTY_ROWS, _EMPTY_T
            if rows.shape[0]:
                self.latest_rms = rows[-1]
            self.samples_total += n
            self.arrival_s = now_s
            self.last_sample_t_s = float(t[-1])
        else:
            t, samples = _EMPTY_T, _EMPTY_ROWS
        angle = source.measured_angle  # None, or a pair of floats as _angle_pair gives
        if angle is not None:
            if type(angle[0]) is not float or type(angle[1]) is not float:
                angle = _angle_pair(angle)
            self.measured_angle = angle
        return now_s, t, samples, rows, times, events

    def _read_once(self, now_s: float) -> _Read:
        """Read and process whatever the source has now (no sinks called here)."""
        if self._fused:
            return self._read_fused(now_s)
        source = self.source
        with self.source_lock:
            chunk = source.read()
            events = source.drain_events()
        samples = chunk.samples
        if samples.shape[0]:
            t = chunk.t_s
            if type(t) is not np.ndarray or t.dtype != _F64:  # else asarray gives t itself
                t = np.asarray(t, dtype=np.float64)
            offset = self._offset_s
            if offset is None:
                offset = self._offset_s = now_s - float(t[-1])
            if offset != 0.0:  # on the engine's clock the times are used as they come
                t = t + offset
            if type(samples) is not np.ndarray or samples.dtype != _F64:
                samples = np.asarray(samples, dtype=np.float64)
            rows, times = self._pipeline.process(t, samples)
            if rows.shape[0]:
                self.latest_rms = rows[-1]
            else:
                rows, times = _EMPTY_ROWS, _EMPTY_T
            # an EmgChunk has no angle of its own (its slots): skip the failing getattr
            if type(chunk) is not EmgChunk:
                angle = _angle_pair(getattr(chunk, "measured_angle", None))
                if angle is not None:
                    self.measured_angle = angle
            self.samples_total += samples.shape[0]
            self.arrival_s = now_s
            self.last_sample_t_s = float(t[-1])
        else:
            rows, times, t, samples = _EMPTY_ROWS, _EMPTY_T, _EMPTY_T, _EMPTY_ROWS
        src_angle = _angle_pair(getattr(source, "measured_angle", None))
        if src_angle is not None:
            self.measured_angle = src_angle
        return now_s, t, samples, rows, times, events

    def poll(self, now_s: float) -> FrontEndOutput:
        """One tick's input: read inline, or drain what the reader thread queued.

        Sinks (raw storage, connection events) and the watchdog run here, on the
        loop thread, in both modes.
        """
        if self._thread is None:  # inline: one read, its sinks as _deliver calls them
            if self._fused:
                _, t, samples, rows, times, events = self._read_fused(now_s)
            else:
                _, t, samples, rows, times, events = self._read_once(now_s)
            for ev in events:
                self._on_connection(ev)
            n = t.shape[0]
            if n:
                self._on_raw(t, samples)
        else:
            n, rows, times = self._drain()
        wd = self.watchdog.update(now_s, n)
        # the named tuple's own __new__ is a Python function around this same call
        return _new_tuple(
            FrontEndOutput, (n, rows, times, self.arrival_s, self.last_sample_t_s, wd)
        )

    def _deliver(self, t: np.ndarray, samples: np.ndarray, events: list[Any]) -> None:
        """A read's connection events and raw samples to their sinks (loop thread)."""
        for ev in events:
            self._on_connection(ev)
        if t.shape[0]:
            self._on_raw(t, samples)

    def _drain(self) -> tuple[int, np.ndarray, np.ndarray]:
        """The reads the reader thread queued: sinks called, rows joined."""
        reads = []
        while self._queue:
            reads.append(self._queue.popleft())
        n = 0
        rows_l, times_l = [], []
        for _, t, samples, rows, times, events in reads:
            self._deliver(t, samples, events)
            n += t.shape[0]
            if rows.shape[0]:
                rows_l.append(rows)
                times_l.append(times)
        if len(rows_l) == 1:
            return n, rows_l[0], times_l[0]
        if rows_l:
            return n, np.concatenate(rows_l, axis=0), np.concatenate(times_l)
        return n, _EMPTY_ROWS, _EMPTY_T

    # ----- the reader thread ----------------------------------------------------------

    def start_thread(self, clock: Any, period_s: float = 0.005) -> None:
        """Read the source every ``period_s`` on a thread of its own (absolute deadlines);
        the loop then only drains the queue. Errors are counted in ``read_errors``."""
        if self._thread is not None:
            return
        self._stop.clear()

        def run() -> None:
            t0 = clock.now()
            k = 0
            while not self._stop.is_set():
                k += 1
                clock.sleep_until(t0 + k * period_s)
                start = clock.now()
                try:
                    self._queue.append(self._read_once(start))
                except Exception as exc:  # counted; the loop sees a stall if it persists
                    self.read_errors += 1
                    self.last_error = f"{type(exc).__name__}: {exc}"
                self.read_compute.add(clock.now() - start)
                behind = int((clock.now() - t0) / period_s)
                if behind > k + 1:
                    k = behind  # fell behind (a slow device read): skip, do not burst

        self._thread = threading.Thread(target=run, name="impedance-emg-reader", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the reader thread (if any) and the source."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(2.0)
        with self.source_lock:
            self.source.stop()

    def describe(self) -> dict[str, Any]:
        return {
            "source": self.source.describe(),
            "features": self.features.describe(),
            "quality": self.quality.report.to_dict(),
            "time_offset_s": self._offset_s,
        }


_EMPTY_ROWS = np.zeros((0, 0))
_new_tuple = tuple.__new__
_F64 = np.dtype(np.float64)
_EMPTY_T = np.zeros(0)
