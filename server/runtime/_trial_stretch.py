"""The tick's steps by stretches: quiet steps in compiled code, the rest step by step.

A quiet step is one at which the reaching task would only move its clock: no event,
no trial start or end. Once per trial phase (whenever the task's state changes other
than by its clock) ``server.task.quiet_rules`` gives the cursor window, the field state
and the time rules that keep the task quiet; they go into the stretch's ``watch``
vector, and the controller's ``run_stretch`` (M: ``server.kernels``, B:
``server.intent``) steps the controller, evaluates the field, writes the ``state`` rows
and their times into a block of the session's row buffer in one compiled call, and
returns at the first step the task must see (a window crossed, the field switched, a
time rule firing, a time the task refuses). That step's task part runs here exactly as
in ``reference_ms`` (``task_ms``, ``store_row``), and so does every step that needs
Python anyway: a trial start, the segment's end, a state the kernel leaves to the
per-step path. Pause holds the plant: rows of the held signals, written as a block.

Per tick this makes a few Python operations instead of about ten calls per 1 ms step;
the results are the reference's to the bit (``tests/runtime/test_trial_stretch.py``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from server.intent.stretch import (
    BAIL,
    CLAUSE_SIZE,
    MAX_CLAUSES,
    N_WATCH,
    STOP,
    W_CLAUSES,
    W_N_CLAUSES,
    W_PAUSED_S,
    W_START_RAD,
    W_T_LAST,
    W_TARGET_RAD,
    W_TASK,
    W_USE_FIELD,
    W_WINDOW,
)
from server.runtime._intent import StepSignalsLike
from server.runtime._trial_rows import signal_columns, state_row_template
from server.runtime._trial_tick import reference_ms, store_row, task_ms
from server.task import QuietPlan, quiet_rules

if TYPE_CHECKING:
    from server.runtime._act_trials import Trials
    from server.runtime._session import LiveSession

__all__ = ["StretchController", "StretchPlan", "stretch_steps"]

_NO_FIELD = np.zeros(1)  # the field argument when the block has none (never read)
# QuietRules' window (QuietPlan's fields but n_steps, in order): W_WINDOW .. W_N_CLAUSES
assert W_WINDOW + len(QuietPlan._fields) - 1 == W_N_CLAUSES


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
        t: NDArray[np.float64],
        t_rows: NDArray[np.float64],
    ) -> tuple[int, int, StretchSignals | None]: ...


class StretchPlan:
    """What the stretches of a segment keep from one to the next: the ``watch`` vector,
    the task state it was planned for (``state``, compared by identity: a new state is
    the task's step, start or abort; the quiet steps' clock waits in ``quiet_t_s``,
    ``ReachingTask``'s, and leaves the state as it is), whether that
    state can be quiet, the row template and the columns a stretch writes."""

    __slots__ = ("cols", "quiet", "state", "template", "template_cols", "watch")

    def __init__(self, row_index: dict[str, int], start_rad: float) -> None:
        self.watch = np.zeros(N_WATCH)
        self.watch[W_START_RAD] = start_rad
        self.state: Any = None
        self.quiet = False
        self.template = np.zeros(0)
        self.cols = signal_columns(row_index)  # the step signals' columns (S_* order)
        self.template_cols = (row_index["u_flex"], row_index["u_ext"], row_index["tick_compute_s"])


def stretch_steps(
    tr: Trials, s: LiveSession, ctrl: StretchController, step_t_s: NDArray[np.float64]
) -> None:
    """The tick's steps at session times ``step_t_s`` (n,) [s], as ``reference_steps``."""
    buf = s.state_rows
    n = len(step_t_s)
    i = 0
    run_task = not (tr.waiting or tr.paused or tr.done)
    plan = tr.stretch
    w = plan.watch
    fv = tr.field_vector
    field = fv if fv is not None else _NO_FIELD
    i_flex, i_ext, i_compute = plan.template_cols
    paused_s = 0.0
    task = tr.task
    while i < n:
        if tr.paused:
            _held_rows(tr, s, step_t_s[i:])
            return
        st = task.state  # (its clock may lag: task.quiet_t_s, the quiet steps' time)
        if st is not plan.state:  # the task moved: plan its new phase
            _plan(tr, s, st)
        if run_task:
            if not plan.quiet:  # a trial starts, the segment ends, the rest's first step
                run_task = reference_ms(tr, s, float(step_t_s[i]), run_task)
                i += 1
                continue
            paused_s = tr.task_clock.total_s  # task_clock.task_t, step by step
            w[W_PAUSED_S] = paused_s
            t_quiet = task.quiet_t_s
            w[W_T_LAST] = st.t_last_s if t_quiet is None else t_quiet
        w[W_TASK] = run_task
        rest = step_t_s[i:] if i else step_t_s
        t_blk, rows = buf.reserve(n - i)  # never empty: a full buffer flushes first
        template = plan.template
        template[i_flex] = tr.u[0]  # what fill_state_row writes there
        template[i_ext] = tr.u[1]
        template[i_compute] = s.last_tick_compute_s
        k, status, sig = ctrl.run_stretch(
            len(rows), float(tr.sig.q_f_rad), w, field, rows, template, plan.cols, rest, t_blk
        )
        quiet = k - 1 if status == STOP else k
        buf.commit(quiet)
        if sig is not None:
            tr.sig = sig
            tr.tau_ext_nm = float(sig.tau_ext_nm)
        if run_task and quiet:  # t - 0.0 is t, to the bit (task_t's subtraction)
            # quiet_advance(st, that time), deferred to the task's next use of its clock
            task.quiet_t_s = float(rest[quiet - 1]) - paused_s
        if status == STOP:  # the task's part of the stretch's last step
            t = float(rest[k - 1])
            run_task = task_ms(tr, s, t, tr.tau_ext_nm, run_task)
            store_row(tr, s, t)
        elif status == BAIL:  # the next step is the per-step path's
            run_task = reference_ms(tr, s, float(rest[k]), run_task)
            k += 1
        i += k


def _plan(tr: Trials, s: LiveSession, st: Any) -> None:
    """The watch entries, quietness and row template of task state ``st``."""
    plan = tr.stretch
    w = plan.watch
    w[W_USE_FIELD] = tr.field_vector is not None and st.target_visible
    w[W_TARGET_RAD] = st.target_rad
    rules = quiet_rules(st, tr.config)
    plan.quiet = rules is not None
    if rules is not None:
        clauses = rules.clauses
        assert len(clauses) <= MAX_CLAUSES
        w[W_WINDOW:W_N_CLAUSES] = rules.window
        w[W_N_CLAUSES] = len(clauses)
        for k, clause in enumerate(clauses):
            o = W_CLAUSES + CLAUSE_SIZE * k
            w[o : o + CLAUSE_SIZE] = clause
    plan.template = _template(tr, s, tr.tau_ext_nm)
    plan.state = st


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
