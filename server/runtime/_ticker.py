"""One loop tick of the open session (runs on the loop thread, under the engine lock).

    front end (read source, store raw EMG, quality, streaming RMS)
    -> normalise (store raw and normalised features)
    -> activity (controller + plant + task steps at 1 ms, state / cue rows)
    -> frame to "state" at <= publish_hz, scene at <= scene_hz

Every stage is guarded separately: an exception in one is a counted fault and the
tick goes on with the next stage, so a failing source, store or controller never
stops the loop or the others.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from time import perf_counter
from typing import Any

import numpy as np

from server.runtime._activity import TickContext
from server.runtime._loop import TickInfo
from server.runtime._runner import SessionRunner
from server.runtime.payloads import StateFrame

ScenePose = dict[str, float | None]  # q_f_rad, q_r_rad, tau_ext_nm, target_rad

SLOW_TICK_S = 1e-3  # ticks above this compute time are kept in Ticker.slow_ticks


class Ticker:
    """Runs the tick of whichever runner is current; owns the frame decimation."""

    def __init__(
        self,
        *,
        step_s: float,
        steps_per_tick: int,
        max_catchup_ticks: int,
        publish_hz: float,
        scene_hz: float,
        offer_state: Callable[[str, StateFrame], None],
        offer_scene: Callable[[str, ScenePose], None] | None,
    ) -> None:
        self.step_s = step_s
        self.steps_per_tick = steps_per_tick
        self.max_catchup_ticks = max_catchup_ticks
        self.frame_period_s = 1.0 / publish_hz
        self.scene_period_s = 1.0 / scene_hz
        self._offer_state = offer_state
        self._offer_scene = offer_scene
        self._next_frame_s = -math.inf
        self._next_scene_s = -math.inf
        self.seq = 0
        self.last_frame: StateFrame | None = None
        # No page watches (a headless engine): no frame per frame period; a snapshot
        # builds the current one (latest_frame). See frames_on_demand().
        self.on_demand = False
        # n_steps -> ((n,) step offsets from the tick's time, the first of them as a float)
        self._offsets: dict[int, tuple[np.ndarray, float]] = {}
        # (t_s, front end s, activity s, flush+publish s, phase, steps) of ticks > 1 ms
        self.slow_ticks: deque[tuple[float, float, float, float, str, int]] = deque(maxlen=64)

    def frames_on_demand(self) -> None:
        """Build state frames only when asked (``latest_frame``), not every frame period:
        for an engine nobody subscribes to. A frame reads the state and changes nothing,
        so the session runs the same; one frame cost ~100 µs (pydantic), 1.5 µs per tick
        even at one frame a simulated second. Refused with a scene: it follows the
        frames."""
        if self._offer_scene is not None:
            raise ValueError("frames on demand: the scene is updated from the published frames")
        self.on_demand = True

    def latest_frame(self, runner: SessionRunner) -> StateFrame | None:
        """The newest state frame (for a snapshot): the last published one, or on demand
        a frame built now at the last simulated step's time. Under the engine lock."""
        if not self.on_demand:
            return self.last_frame
        self.seq += 1
        self.last_frame = self.frame(runner, runner.session.t_sim_s)
        return self.last_frame

    def reset(self) -> None:
        """Forget the frame schedule (a session was opened: its time base differs)."""
        self._next_frame_s = self._next_scene_s = -math.inf
        self.last_frame = None

    def _offsets_of(self, n: int) -> tuple[np.ndarray, float]:
        off = -self.step_s * np.arange(n - 1, -1, -1, dtype=np.float64)
        self._offsets[n] = entry = (off, float(off[0]))
        return entry

    def steps_after(self, t_s: float, n: int, t_sim_s: float) -> np.ndarray:
        """(m,) times [s] of the ``n`` 1 ms steps of a tick at ``t_s`` (the last one at
        ``t_s``) that lie after ``t_sim_s``: a step already simulated (or a command's
        time) is never simulated again. ``m <= n``; the last time, if any, is ``t_s``.

        The first step's time is compared as a float (``t_s + off[0]`` is the same IEEE
        sum numpy computes); the array is filtered only when that step is not new.
        ``tests/runtime/test_ticker.py`` holds the array-first version as the reference.
        """
        off, first = self._offsets.get(n) or self._offsets_of(n)
        steps: np.ndarray = t_s + off
        if t_s + first <= t_sim_s:
            steps = steps[steps > t_sim_s + 1e-9]
        return steps

    def tick(self, runner: SessionRunner, info: TickInfo) -> None:
        c0 = perf_counter()
        s = runner.session
        t = s.time(info.deadline_s)
        periods = info.periods
        if periods > self.max_catchup_ticks:
            s.faults.record(
                "catchup_limited", t, f"{periods} periods late; simulated {self.max_catchup_ticks}"
            )
            periods = self.max_catchup_ticks
        fe_out = None
        rows_raw = _EMPTY
        rows_norm = None
        fe = s.frontend
        if fe is not None:
            try:
                fe_out = fe.poll(info.now_s)
                rows_raw = fe_out.rows
            except Exception as exc:
                s.faults.record("source", t, f"{type(exc).__name__}: {exc}")
            if fe_out is not None and fe_out.watchdog is not None:
                self._watchdog(runner, t, fe_out.watchdog)
            if rows_raw.shape[0]:
                try:
                    rows_norm = s.normalize(rows_raw, runner.normalizer())
                except Exception as exc:
                    s.faults.record("features", t, f"{type(exc).__name__}: {exc}")
                s.store_features(fe_out.row_t_s, rows_raw, rows_norm)  # type: ignore[union-attr]
        c1 = perf_counter()
        steps = self.steps_after(t, periods * self.steps_per_tick, s.t_sim_s)
        if steps.shape[0]:
            # The last step is at t: t + (-0.0) is t itself, bit for bit.
            s.t_sim_s = t
        # The named tuple built by tuple.__new__ directly: the same object as
        # TickContext(...) without its generated Python __new__ (~0.2 µs per tick).
        ctx = _new_tuple(TickContext, (t, steps, rows_raw, rows_norm, fe_out, s))
        try:
            runner.on_tick(ctx)
            s.screen = runner.screen()  # read by a virtual participant's source
        except Exception as exc:
            s.faults.record("activity", t, f"{type(exc).__name__}: {exc}")
        c2 = perf_counter()
        s.maybe_flush(t)
        if not self.on_demand and t >= self._next_frame_s:
            self._next_frame_s = _next_slot(self._next_frame_s, self.frame_period_s, t)
            self._publish_frame(runner, t)
        if self._offer_scene is not None and t >= self._next_scene_s:
            self._next_scene_s = _next_slot(self._next_scene_s, self.scene_period_s, t)
            self._scene(runner)
        c3 = perf_counter()
        if c3 - c0 > SLOW_TICK_S:  # where the time of slow ticks went (diagnostics)
            self.slow_ticks.append(
                (t, c1 - c0, c2 - c1, c3 - c2, runner.phase, int(steps.shape[0]))
            )

    def _watchdog(self, runner: SessionRunner, t: float, what: str) -> None:
        s = runner.session
        fe = s.frontend
        timeout = fe.watchdog.timeout_s if fe is not None else 0.0
        if what == "stalled":
            s.faults.record("source_stalled", t, f"no EMG samples for more than {timeout:g} s")
            s.emit("source_stalled", t, {"timeout_s": timeout, "source": s.source_kind})
        else:
            s.emit("source_recovered", t, {"source": s.source_kind})

    def frame(self, runner: SessionRunner, t: float) -> StateFrame:
        s = runner.session
        fe = s.frontend
        frame: dict[str, Any] = dict(
            t_s=t,
            seq=self.seq,
            session_id=s.session_id,
            phase=runner.phase,
            activations=[],
            emg_rms=[] if fe is None else [float(v) for v in fe.latest_rms],
            emg_t_s=None
            if fe is None or fe.last_sample_t_s is None
            else s.time(fe.last_sample_t_s),
            arrival_t_s=None if fe is None else fe.arrival_s,
            source_state=None if fe is None else str(fe.source.state.value),
            source_stalled=False if fe is None else fe.watchdog.stalled,
            dwell_progress=0.0,
            target_visible=False,
            paused=runner.activity is not None and runner.activity.paused,
        )
        frame.update(runner.frame(t))  # the activity's fields (names checked by StateFrame)
        return StateFrame(**frame)

    def _publish_frame(self, runner: SessionRunner, t: float) -> None:
        self.seq += 1
        frame = self.frame(runner, t)
        self.last_frame = frame
        self._offer_state("state", frame)

    def _scene(self, runner: SessionRunner) -> None:
        f = self.last_frame
        if f is None or f.q_f_deg is None or self._offer_scene is None:
            return
        target = f.target_deg
        self._offer_scene(
            "scene",
            {
                "q_f_rad": math.radians(f.q_f_deg),
                "q_r_rad": math.radians(f.q_r_deg or 0.0),
                "tau_ext_nm": f.tau_ext_nm or 0.0,
                "target_rad": None if target is None else math.radians(target),
            },
        )


def _next_slot(slot_s: float, period_s: float, t_s: float) -> float:
    """The next slot on the grid slot + k*period after ``t_s`` (restart the grid if
    we fell behind by more than a period)."""
    nxt = slot_s + period_s
    return nxt if nxt > t_s else t_s + period_s


_EMPTY = np.zeros((0, 0))
_new_tuple = tuple.__new__
