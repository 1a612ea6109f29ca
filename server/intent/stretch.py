"""A stretch of quiet 1 ms steps in compiled code: the shared pieces of M's and B's
``run_stretch`` (the trial loop's fast path, ``server.runtime._trial_stretch``).

A stretch steps the controller up to ``n`` times under the force field, writing one
``state`` row per step into a block of the session's row buffer, and stops at the first
step the trial's rules must see: the cursor (q_f after the step) crossing the edge of a
window, the field switching on or off, a non-finite cursor, or a step whose time the
caller's time rules mark (a rule fires there, or the task would refuse the time).
Python runs the task's step of that one step exactly as the per-step path does and
continues. Nothing here knows the task: the caller says which window, which field
state and which times keep the stretch quiet.

``watch`` (N_WATCH,) float64, indices W_*: flags are 1.0 / 0.0.

- W_USE_FIELD: tau_ext = the field at the previous step's q_f (else 0.0);
  W_TARGET_RAD, W_START_RAD: the trial's target and start [rad] for the field.
- W_TASK: the task is stepped after every step (else no step stops the stretch).
- W_WINDOW: watch the window ``abs(q_f - W_CENTRE_RAD) * W_SCALE <= W_LIMIT`` (the
  task's own expression, so the same rounding); W_INSIDE: its state while quiet.
- W_FIELD_WATCH: stop when ``(tau_ext != 0) != W_FIELD_ON``.
- Time rules (only with W_TASK): a step at session time t has the task time ``tt = t -
  W_PAUSED_S``; it is a stop when ``tt`` is not finite or below the previous step's
  (the first step's: W_T_LAST), or when the clauses fire. Clause k (k < W_N_CLAUSES) is
  ``v >= thr`` with ``v = tt - ref``, or ``max(0.0, tt - ref)`` when ``clamp``, at
  W_CLAUSES + CLAUSE_SIZE * k as (ref, thr, clamp, end); the clauses form groups
  (``end`` closes one), a group fires when all its clauses hold, the rules when any
  group fires (an "or" of "and"s: the task's own comparisons, so the same rounding).

Row columns: ``cols`` (N_SIG,) int64, the row column of each signal S_* (the step's
signals in ``StepSignals``' units); a row is ``template`` (the columns that stay the
same over the stretch) with the first ``n_sig`` signals written over it. Each step
has its session time in ``t`` (>= n,) [s]; a written row's time goes to ``t_rows``.

Return of ``run_stretch``: ``(k, status)``: DONE: k = n quiet steps, all rows written;
STOP: k steps, the k-th a stop (stepped, no row written: the caller writes it after the
task's step); BAIL: k quiet steps written, the next one not stepped (a non-finite
controller state: the per-step path runs it and reports whatever it raises).
"""

from __future__ import annotations

import math

import numpy as np
from numba.extending import register_jitable
from numpy.typing import NDArray

from server.control import force_field_torque_nm

__all__ = [
    "BAIL",
    "CLAUSE_SIZE",
    "DONE",
    "MAX_CLAUSES",
    "N_SIG",
    "N_SIG_NO_ACTIVATIONS",
    "N_WATCH",
    "SIGNAL_COLUMNS",
    "STOP",
    "S_A_EXT",
    "S_A_FLEX",
    "S_D",
    "S_DQ_F",
    "S_DQ_R",
    "S_K",
    "S_Q_F",
    "S_Q_R",
    "S_TAU_EXT",
    "S_TAU_F",
    "S_TAU_R",
    "W_CENTRE_RAD",
    "W_CLAUSES",
    "W_FIELD_ON",
    "W_FIELD_WATCH",
    "W_INSIDE",
    "W_LIMIT",
    "W_N_CLAUSES",
    "W_PAUSED_S",
    "W_SCALE",
    "W_START_RAD",
    "W_TARGET_RAD",
    "W_TASK",
    "W_T_LAST",
    "W_USE_FIELD",
    "W_WINDOW",
    "stretch_stop",
    "stretch_torque_nm",
    "time_stop",
    "write_stretch_row",
]

# Status of a stretch.
DONE = 0
STOP = 1
BAIL = 2

# watch vector
W_USE_FIELD = 0
W_TARGET_RAD = 1
W_START_RAD = 2
W_TASK = 3
W_PAUSED_S = 4
W_T_LAST = 5
# From W_WINDOW on: what stays the same over a trial's phase (the caller's plan).
W_WINDOW = 6
W_CENTRE_RAD = 7
W_SCALE = 8
W_LIMIT = 9
W_INSIDE = 10
W_FIELD_WATCH = 11
W_FIELD_ON = 12
W_N_CLAUSES = 13
W_CLAUSES = 14
CLAUSE_SIZE = 4  # (ref, thr, clamp, end)
MAX_CLAUSES = 4
N_WATCH = W_CLAUSES + CLAUSE_SIZE * MAX_CLAUSES

# Signals of a step, in the order of ``cols``.
S_Q_R = 0
S_DQ_R = 1
S_Q_F = 2
S_DQ_F = 3
S_TAU_R = 4
S_TAU_F = 5
S_TAU_EXT = 6
S_K = 7
S_D = 8
S_A_EXT = 9
S_A_FLEX = 10
N_SIG = 11
N_SIG_NO_ACTIVATIONS = 9  # B has no activations: its rows leave a_ext, a_flex as they are
# The ``state`` row's column of each signal (``server.storage.state_schema`` names).
SIGNAL_COLUMNS = (
    "q_r_rad",
    "dq_r_rad_s",
    "q_f_rad",
    "dq_f_rad_s",
    "tau_r_nm",
    "tau_f_nm",
    "tau_ext_nm",
    "k_nm_rad",
    "d_nm_s_rad",
    "a_ext",
    "a_flex",
)


@register_jitable
def stretch_torque_nm(
    q_f_prev_rad: float, watch: NDArray[np.float64], field: NDArray[np.float64]
) -> float:
    """tau_ext [N·m] of the next step: the field at the previous step's q_f [rad] when
    it acts (W_USE_FIELD), else 0.0; what the per-step path computes."""
    if watch[W_USE_FIELD] == 0.0:
        return 0.0
    return force_field_torque_nm(q_f_prev_rad, watch[W_TARGET_RAD], watch[W_START_RAD], field)


@register_jitable
def stretch_stop(q_f_rad: float, tau_ext_nm: float, watch: NDArray[np.float64]) -> bool:
    """True when the task must see this step: a non-finite cursor (the task refuses it),
    a window crossed, the field switched (see the module docstring)."""
    if watch[W_TASK] == 0.0:
        return False
    if not math.isfinite(q_f_rad):
        return True
    if watch[W_WINDOW] != 0.0:
        inside = abs(q_f_rad - watch[W_CENTRE_RAD]) * watch[W_SCALE] <= watch[W_LIMIT]
        if inside != (watch[W_INSIDE] != 0.0):
            return True
    field_on = tau_ext_nm != 0.0
    return watch[W_FIELD_WATCH] != 0.0 and field_on != (watch[W_FIELD_ON] != 0.0)


@register_jitable
def time_stop(tt: float, prev_tt: float, watch: NDArray[np.float64]) -> bool:
    """True when the step at task time ``tt`` [s] is the task's (see the module
    docstring): a time it refuses (not finite, below ``prev_tt``) or a rule firing."""
    if not math.isfinite(tt) or tt < prev_tt:
        return True
    acc = True
    for k in range(int(watch[W_N_CLAUSES])):
        o = W_CLAUSES + CLAUSE_SIZE * k
        v = tt - watch[o]
        if watch[o + 2] != 0.0 and not v > 0.0:  # max(0.0, v), a NaN giving 0.0 as there
            v = 0.0
        acc = acc and v >= watch[o + 1]
        if watch[o + 3] != 0.0:
            if acc:
                return True
            acc = True
    return False


@register_jitable
def write_stretch_row(
    rows: NDArray[np.float64],
    j: int,
    template: NDArray[np.float64],
    cols: NDArray[np.int64],
    sig: NDArray[np.float64],
    n_sig: int,
) -> None:
    """Row ``j`` of ``rows`` (m, c) = ``template`` (c,) with the first ``n_sig`` signals
    of ``sig`` (N_SIG,) at their columns ``cols``."""
    rows[j, :] = template
    for i in range(n_sig):
        rows[j, cols[i]] = sig[i]
