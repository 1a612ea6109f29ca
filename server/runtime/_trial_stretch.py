"""The tick's steps by stretches: quiet steps in compiled code, the rest step by step.

A quiet step is one at which the reaching task would only move its clock: no event,
no trial start or end. ``server.task.quiet_plan`` says how long the task stays quiet
by time alone and which cursor window and field state keep it quiet; the controller's
``run_stretch`` (M: ``server.kernels``, B: ``server.intent``) steps the controller,
evaluates the field and writes the ``state`` rows into a block of the session's row
buffer in one compiled call, and returns at the first step the task must see. That
step's task part runs here exactly as in ``reference_ms`` (``task_ms``, ``store_row``),
and so does every step that needs Python anyway: a trial start, the segment's end, a
state the kernel leaves to the per-step path. Pause holds the plant: rows of the held
signals, written as a block.

Per tick this makes a few Python calls instead of about ten per 1 ms step; the
results are the reference's to the bit (``tests/runtime/test_trial_stretch.py``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

from server.intent.stretch import (
    BAIL,
    STOP,
    W_CENTRE_RAD,
    W_FIELD_ON,
    W_FIELD_WATCH,
    W_INSIDE,
    W_LIMIT,
    W_SCALE,
    W_START_RAD,
    W_STOP_LAST,
    W_TARGET_RAD,
    W_TASK,
    W_USE_FIELD,
    W_WINDOW,
)
from server.runtime._intent import StepSignalsLike
from server.runtime._trial_rows import state_row_template
from server.runtime._trial_tick import reference_ms, store_row, task_ms
from server.task import quiet_advance, quiet_plan

if TYPE_CHECKING:
    from server.runtime._act_trials import Trials
    from server.runtime._session import LiveSession

__all__ = ["StretchController", "stretch_steps"]

_NO_FIELD = np.zeros(1)  # the field argument when the block has none (never read)
_W_PLAN_END = W_FIELD_ON + 1  # the watch entries W_WINDOW .. W_FIELD_ON come from the plan
# QuietPlan's window fields in its order: window, centre, scale, limit, inside, field
_PLAN_ORDER = (W_WINDOW, W_CENTRE_RAD, W_SCALE, W_LIMIT, W_INSIDE, W_FIELD_WATCH, W_FIELD_ON)
assert tuple(range(W_WINDOW, _W_PLAN_END)) == _PLAN_ORDER


class StretchSignals(StepSignalsLike, Protocol):
    """A step's signals with the external torque it ran under [N·m]."""

    @property
    def tau_ext_nm(self) -> float: ...


class StretchController(Protocol):
    """A controller that steps a stretch in compiled code (``server.intent.stretch``)."""

    def run_stretch(
        self,
        n: int,
        q_f_prev_rad: float,
        watch: NDArray[np.float64],
        field: NDArray[np.float64],
        rows: NDArray[np.float64],
        template: NDArray[np.float64],
        cols: NDArray[np.int64],
    ) -> tuple[int, int, StretchSignals | None]: ...


def stretch_steps(
    tr: Trials, s: LiveSession, ctrl: StretchController, step_t_s: NDArray[np.float64]
) -> None:
    """The tick's steps at session times ``step_t_s`` (n,) [s], as ``reference_steps``."""
    buf = s.state_rows
    n = len(step_t_s)
    i = 0
    run_task = not (tr.waiting or tr.paused or tr.done)
    w = tr.watch
    fv = tr.field_vector
    field = fv if fv is not None else _NO_FIELD
    w[W_START_RAD] = tr.config.start_rad
    while i < n:
        if tr.paused:
            _held_rows(tr, s, step_t_s[i:])
            return
        st = tr.task.state
        if run_task and not st.active:  # a trial starts or the segment ends here
            run_task = reference_ms(tr, s, float(step_t_s[i]), run_task)
            i += 1
            continue
        rest = step_t_s[i:] if i else step_t_s
        want, stop_last = n - i, False
        tt = None
        if run_task:
            paused_s = tr.task_clock.total_s  # task_clock.task_t, step by step
            tt = rest - paused_s if paused_s else rest  # t - 0.0 is t, to the bit
            plan = quiet_plan(st, tr.config, tt)
            if plan is None:
                run_task = reference_ms(tr, s, float(rest[0]), run_task)
                i += 1
                continue
            if plan.n_steps < want:  # a time rule fires at step n_steps
                want, stop_last = plan.n_steps + 1, True
            window = plan[1:]  # W_WINDOW .. W_FIELD_ON, in QuietPlan's order
            if window != tr.watch_window:  # written when it changes (a trial's phase)
                w[W_WINDOW:_W_PLAN_END] = window
                tr.watch_window = window
        w[W_TASK] = run_task
        t_blk, rows = buf.reserve(want - stop_last)
        if len(rows) < want - stop_last:  # the buffer flushes before the rest
            want, stop_last = len(rows), False
        w[W_STOP_LAST] = stop_last
        w[W_USE_FIELD] = fv is not None and st.target_visible
        w[W_TARGET_RAD] = st.target_rad
        template = _stretch_template(tr, s) if len(rows) else _NO_FIELD
        k, status, sig = ctrl.run_stretch(
            want, float(tr.sig.q_f_rad), w, field, rows, template, tr.signal_cols
        )
        quiet = k - 1 if status == STOP else k
        t_blk[:quiet] = rest[:quiet]
        buf.commit(quiet)
        if sig is not None:
            tr.sig = sig
            tr.tau_ext_nm = float(sig.tau_ext_nm)
        if tt is not None and quiet:
            tr.task.state = quiet_advance(st, float(tt[quiet - 1]))
        if status == STOP:  # the task's part of the stretch's last step
            t = float(rest[k - 1])
            run_task = task_ms(tr, s, t, tr.tau_ext_nm, run_task)
            store_row(tr, s, t)
        elif status == BAIL:  # the next step is the per-step path's
            run_task = reference_ms(tr, s, float(rest[k]), run_task)
            k += 1
        i += k


def _held_rows(tr: Trials, s: LiveSession, times: NDArray[np.float64]) -> None:
    """Paused: the rows of the held signals, no force, at ``times`` (m,) [s]."""
    tr.tau_ext_nm = 0.0
    template = _template(tr, s, 0.0)
    buf = s.state_rows
    i = 0
    while i < len(times):
        t_blk, rows = buf.reserve(len(times) - i)
        m = len(rows)
        rows[:] = template
        t_blk[:] = times[i : i + m]
        buf.commit(m)
        i += m


def _stretch_template(tr: Trials, s: LiveSession) -> NDArray[np.float64]:
    """The stretch's row template (the signals are written over it): rebuilt when the
    task's phase, trial or target changes, else only its excitations and the tick's
    compute time are set again (the rest of a row is the same from stretch to stretch)."""
    st = tr.task.state
    key = (st.phase, st.trial, st.target_rad)
    cached = tr.stretch_template
    if cached is None or cached[0] != key:
        cached = tr.stretch_template = (key, _template(tr, s, tr.tau_ext_nm))
        return cached[1]
    row = cached[1]
    i_flex, i_ext, i_compute = tr.template_cols
    row[i_flex] = tr.u[0]  # what fill_state_row writes there
    row[i_ext] = tr.u[1]
    row[i_compute] = s.last_tick_compute_s
    return row


def _template(tr: Trials, s: LiveSession, tau_ext_nm: float) -> NDArray[np.float64]:
    return state_row_template(
        len(s.state_rows.columns),
        tr.row_index,
        tr.sig,
        tr.task.state,
        tau_ext_nm,
        tr.u,
        tr.width_rad,
        tr.step.block_index,
        s.last_tick_compute_s,
    )
