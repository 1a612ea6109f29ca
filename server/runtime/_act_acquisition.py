"""Training-data acquisition: the cue task at the 1 ms step rate (DESIGN §3.10).

Every step writes a ``cue`` row (cue on both axes, measured angle if any, the
repetition and its instruction); the cue task's events (``acquisition_start``,
``rep_start``, ``rep_end``, ``rep_aborted``, ``redo``, ``paused``, ``resumed``,
``acquisition_end``) are stored durably and published; "repetition X of Y" goes to
the "progress" topic. Raw EMG and features are stored by the front end as always.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from server.runtime._activity import Activity, CommandRefusedError, Screen, TickContext
from server.runtime._session import LiveSession
from server.runtime._streams import AXIS_CODES, COCONTRACTION_CODES
from server.task import (
    AcquisitionEnd,
    CueConfig,
    CuePhase,
    CueTask,
    TaskEvent,
    TaskStateError,
    cue_trajectory,
)


class Acquisition(Activity):
    phase = "acquisition"

    def __init__(self, step_index: int | None, config: CueConfig) -> None:
        super().__init__()
        self.step_index = step_index
        self.task = CueTask(config)
        self._cue = (0.0, 0.0)
        self._idx: dict[str, int] = {}

    def start(self, t_s: float, session: LiveSession) -> None:
        if session.frontend is None:
            raise CommandRefusedError("select an EMG source first")
        self._idx = session.cue_rows.index
        self._events(self.task.start(t_s), session)
        self._progress(t_s, session)

    def _events(self, events: Sequence[TaskEvent], session: LiveSession) -> None:
        for ev in events:
            rec = ev.to_record()
            kind, t = rec.pop("kind"), rec.pop("t_s")
            session.emit(kind, t, rec)
            if kind in ("rep_start", "rep_end", "redo", "rep_aborted"):
                self._progress(t, session)
            if isinstance(ev, AcquisitionEnd):
                self.done, self.outcome = True, "completed"

    def _progress(self, t_s: float, session: LiveSession) -> None:
        x, y = self.task.progress()
        rep = self.task.state.upcoming(self.task.config)
        session.set_progress(
            "acquisition",
            {
                "repetition": x,
                "of": y,
                "n_repetitions": y,
                "text": f"repetition {x} of {y}",
                "axis": None if rep is None else rep.axis,
                "cocontraction": None if rep is None else rep.cocontraction,
                "running": self.task.state.phase is CuePhase.RUNNING,
                "can_redo": self.task.state.can_redo,
                "t_s": t_s,
            },
        )

    def _boundary_s(self) -> float:
        """Next time at which the cue task can change state (end of rest / repetition).

        Between boundaries ``cue_step`` produces no event and changes nothing but its
        clock, so stepping only at boundaries equals stepping every 1 ms (exactly: the
        same tolerance), and the positions of a segment are computed in one call.
        """
        st = self.task.state
        if st.phase is CuePhase.RUNNING and st.current is not None:
            return st.t_phase_s + self.task.config.repetitions[st.current].duration_s
        if st.phase is CuePhase.REST:
            return st.t_phase_s + self.task.config.rest_s
        return math.inf

    def on_tick(self, ctx: TickContext) -> None:
        s = ctx.session
        times = ctx.step_t_s
        n = times.shape[0]
        i = 0
        while i < n and not self.done:
            # Steps [i, j) see the current state; step j (if any) reaches the boundary.
            b = self._boundary_s() - 1e-9
            j = i + int(np.searchsorted(times[i:], b, side="left"))
            if j > i:
                self._rows(times[i:j], s)
            if j < n:
                self._events(self.task.step(float(times[j])), s)
                self._rows(times[j : j + 1], s)
                j += 1
            i = j

    def _rows(self, times: np.ndarray, s: LiveSession) -> None:
        """Cue rows for ``times`` (constant cue-task state)."""
        state = self.task.state
        meas = s.frontend.measured_angle if s.frontend is not None else None
        rep = None
        if state.phase is CuePhase.RUNNING and state.current is not None:
            rep = self.task.config.repetitions[state.current]
            fe, urd = cue_trajectory(times - state.t_phase_s, rep)
        else:
            fe = urd = np.zeros(times.shape[0])
        idx = self._idx
        for k in range(times.shape[0]):
            r = s.cue_rows.row(float(times[k]))
            r[idx["cue_fe_rad"]] = fe[k]
            r[idx["cue_urd_rad"]] = urd[k]
            if meas is not None:
                r[idx["q_meas_fe_rad"]] = meas[0]
                r[idx["q_meas_urd_rad"]] = meas[1]
            if rep is not None:
                r[idx["attempt"]] = state.attempt
                r[idx["rep_index"]] = rep.index
                r[idx["axis"]] = AXIS_CODES.get(rep.axis, -1)
                r[idx["cocontraction"]] = COCONTRACTION_CODES.get(rep.cocontraction, -1)
            else:
                r[idx["attempt"]] = 0
                r[idx["rep_index"]] = -1
                r[idx["axis"]] = -1
                r[idx["cocontraction"]] = -1
        if times.shape[0]:
            self._cue = (float(fe[-1]), float(urd[-1]))

    def pause(self, t_s: float, session: LiveSession, reason: str = "clinician") -> None:
        self._call(self.task.pause, t_s, session)
        self.paused = True

    def resume(self, t_s: float, session: LiveSession) -> None:
        self._call(self.task.resume, t_s, session)
        self.paused = False

    def redo(self, t_s: float, session: LiveSession) -> None:
        self._call(self.task.redo, t_s, session)
        self.done = False

    def _call(self, fn: Any, t_s: float, session: LiveSession) -> None:
        try:
            events = fn(t_s)
        except TaskStateError as exc:
            raise CommandRefusedError(str(exc)) from None
        self._events(events, session)

    def abort(self, t_s: float, session: LiveSession) -> None:
        if self.task.state.phase in (CuePhase.REST, CuePhase.RUNNING):
            self._events(self.task.pause(t_s), session)
        session.emit("acquisition_aborted", t_s, {"completed": len(self.task.state.completed)})
        self.done, self.outcome = True, "aborted"

    def screen(self) -> Screen:
        rep = self.task.state.upcoming(self.task.config)
        running = self.task.state.phase is CuePhase.RUNNING
        cue = self._cue if running else (0.0, 0.0)
        return (None, None, cue, None if rep is None else rep.cocontraction)

    def frame(self, t_s: float) -> dict[str, Any]:
        rep = self.task.state.upcoming(self.task.config)
        x, y = self.task.progress()
        return {
            "cue_deg": math.degrees(self._cue[0]),
            "cue_urd_deg": math.degrees(self._cue[1]),
            "instruction": None if rep is None else rep.cocontraction,
            "cocontraction": None if rep is None else rep.cocontraction,
            "cue_axis": None if rep is None else rep.axis,
            "repetition": x,
            "repetitions": y,
        }
