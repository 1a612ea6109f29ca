"""The 1 ms steps of one tick of a block of reaching trials (DESIGN §3.9).

Per step: tau_ext from the force field (only while the target is visible, at the
previous step's q_f), one controller step (intent model, controller and plant), one
reaching-task step with the cursor at q_f, one ``state`` row. While paused the plant
is held: no controller step, no force, a row of the held signals.

``reference_steps`` is that, step by step: the readable definition.
``server.runtime._trial_stretch.stretch_steps`` runs the stretches of quiet steps (no
task event, no trial start or end) in compiled code when the controller can, and every
other step through ``reference_ms``, with the same events at the same steps, the same
rows and the same numbers (``tests/runtime/test_trial_stretch.py`` runs both over the
same inputs).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from server.control import force_field_torque_nm
from server.runtime._trial_rows import fill_state_row

if TYPE_CHECKING:
    from server.runtime._act_trials import Trials
    from server.runtime._session import LiveSession

__all__ = ["reference_ms", "reference_steps", "store_row", "task_ms"]


def reference_steps(tr: Trials, s: LiveSession, step_t_s: np.ndarray) -> None:
    """The tick's steps one by one (the reference)."""
    run_task = not (tr.waiting or tr.paused or tr.done)
    for t in step_t_s:
        run_task = reference_ms(tr, s, float(t), run_task)


def reference_ms(tr: Trials, s: LiveSession, t: float, run_task: bool) -> bool:
    """One step at session time ``t`` [s]; ``run_task``: the task is stepped (False
    while the instructions show, once the segment is done, or while the page does not
    show the task). Returns ``run_task`` for the next step."""
    if tr.paused:  # the plant is held and no force acts while paused
        tr.tau_ext_nm = 0.0
        store_row(tr, s, t)
        return run_task
    st = tr.task.state
    tau_ext = 0.0
    fv = tr.field_vector
    if fv is not None and st.target_visible:
        tau_ext = force_field_torque_nm(tr.sig.q_f_rad, st.target_rad, tr.config.start_rad, fv)
    try:
        tr.sig = tr.controller.step(tau_ext)
    except Exception as exc:  # a "controller" fault: the step holds the last signals
        s.faults.record("controller", t, f"step: {exc!r}")
    tr.tau_ext_nm = tau_ext
    run_task = task_ms(tr, s, t, tau_ext, run_task)
    store_row(tr, s, t)
    return run_task


def task_ms(tr: Trials, s: LiveSession, t: float, tau_ext_nm: float, run_task: bool) -> bool:
    """The task's part of the step at ``t`` [s], after the controller's (cursor at
    ``tr.sig.q_f_rad``, the field active when ``tau_ext_nm`` != 0): start the next trial
    or end the segment when none runs, else step the trial and handle its events."""
    if not run_task:
        return False
    if not tr.task.state.active:
        if tr.pos >= len(tr.step.target_indices):
            tr.finish_segment(t, s)
            return False
        if not tr.shown:
            return False  # the participant's page does not show the task yet
        tr.start_trial_at(t, s)
    events = tr.task.step(tr.task_clock.task_t(t), tr.sig.q_f_rad, field_active=tau_ext_nm != 0.0)
    if events:
        tr.task_events(events, t, s)
    return True


def store_row(tr: Trials, s: LiveSession, t: float) -> None:
    """The ``state`` row of the step at ``t`` [s] (signals, task state, excitations)."""
    fill_state_row(
        s.state_rows.row(t),
        tr.row_index,
        tr.sig,
        tr.task.state,
        tr.tau_ext_nm,
        tr.u,
        tr.width_rad,
        tr.step.block_index,
        s.last_tick_compute_s,
    )
