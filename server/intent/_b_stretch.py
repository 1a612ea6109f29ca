"""Method B over a stretch of quiet steps: ``b_step``'s arithmetic n times, compiled.

The trial loop's fast path (``BController.run_stretch``). The step is ``b_step``'s: the
PD law with gravity compensation at the held q_r and the plant's semi-implicit Euler
step, the same ``register_jitable`` functions in the same order, so the same numbers
(``tests/intent/test_b_stretch.py`` compares them bit for bit). See
``server.intent.stretch`` for ``watch``, ``cols`` and the returned ``(k, status)``.

The call takes B's state, signals, gains and joint coefficients packed in one array
``work`` (layout B_*: numba unboxes each array argument on every call, ~0.15 µs each,
as M's ``server.kernels._m_stretch``); the gains and coefficients are float64 as the
scalar arguments were, so the same numbers.

Numba's on-disk cache (``cache=True``) is keyed by this file only: after a change to
what it compiles in (``server.intent.stretch``, the PD law, the plant, gravity), delete
``server/intent/__pycache__/_b_stretch.*.nb[ci]`` (``tests/intent/test_b_stretch.py``
fails while the stretch and ``b_step`` disagree).
"""

from __future__ import annotations

import math

from numba import njit

from server.control import pd_torque_nm
from server.dynamics import gravity_torque_nm, plant_step_scalar

from .stretch import (
    BAIL,
    DONE,
    N_SIG,
    N_SIG_NO_ACTIVATIONS,
    S_D,
    S_DQ_F,
    S_DQ_R,
    S_K,
    S_Q_F,
    S_Q_R,
    S_TAU_EXT,
    S_TAU_F,
    S_TAU_R,
    STOP,
    W_PAUSED_S,
    W_T_LAST,
    W_TASK,
    stretch_stop,
    stretch_torque_nm,
    time_stop,
    write_stretch_row,
)

# x: B's numeric state in and out (q_r [rad], dq_r [rad/s], q_f [rad], dq_f [rad/s]).
X_Q_R = 0
X_DQ_R = 1
X_Q_F = 2
X_DQ_F = 3
N_X = 4

# work: x (N_X), the last step's signals (N_SIG), K [N·m/rad], D [N·m·s/rad], dt [s],
# then the joint's coefficient vector
B_SIG = N_X
B_K = B_SIG + N_SIG
B_D = B_K + 1
B_DT = B_D + 1
B_CV = B_DT + 1


@njit(cache=True, nogil=True)
def run_b_stretch(work, n, q_f_prev, watch, field, rows, template, cols, t, t_rows):
    """Up to ``n`` steps of ``x`` (``work[:N_X]``) in place under the gains, step and
    joint coefficients in ``work`` (layout B_*); ``work[B_SIG:B_K]``: the last step's
    signals in ``StepSignals``' order (layout S_*; q_r .. d, no activations), so the
    caller builds them from one ``tolist``. ``t`` (>= n,): the steps' session times [s].
    Rows into ``rows``, their times into ``t_rows``. Returns (k, status).

    The per-step path runs B in Python, where ``math.sin`` of an infinite angle raises
    (a controller fault there): a non-finite state is left to it (BAIL)."""
    x = work[:N_X]
    sig = work[B_SIG:B_K]
    k_nm_rad = work[B_K]
    d_nm_s_rad = work[B_D]
    dt_s = work[B_DT]
    cv = work[B_CV:]
    task = watch[W_TASK] != 0.0
    paused_s = watch[W_PAUSED_S]
    prev_tt = watch[W_T_LAST]
    q_r = x[X_Q_R]
    dq_r = x[X_DQ_R]
    for j in range(n):
        q_f = x[X_Q_F]
        dq_f = x[X_DQ_F]
        if not (math.isfinite(q_r) and math.isfinite(dq_r) and math.isfinite(q_f)
                and math.isfinite(dq_f) and math.isfinite(q_f_prev)):  # fmt: skip
            return j, BAIL
        stop = False
        if task:  # the task's time rules at this step's task time
            tt = t[j] - paused_s
            stop = time_stop(tt, prev_tt, watch)
            prev_tt = tt
        tau = stretch_torque_nm(q_f_prev, watch, field)
        g_r = gravity_torque_nm(q_r, cv)
        tau_f = pd_torque_nm(q_r, dq_r, q_f, dq_f, k_nm_rad, d_nm_s_rad, g_r)
        q_f1, dq_f1, _ = plant_step_scalar(q_f, dq_f, tau_f, tau, dt_s, cv)
        x[X_Q_F] = q_f1
        x[X_DQ_F] = dq_f1
        sig[S_Q_R] = q_r
        sig[S_DQ_R] = dq_r
        sig[S_Q_F] = q_f1
        sig[S_DQ_F] = dq_f1
        sig[S_TAU_R] = 0.0
        sig[S_TAU_F] = tau_f
        sig[S_TAU_EXT] = tau
        sig[S_K] = k_nm_rad
        sig[S_D] = d_nm_s_rad
        if stop or stretch_stop(q_f1, tau, watch):
            return j + 1, STOP
        write_stretch_row(rows, j, template, cols, sig, N_SIG_NO_ACTIVATIONS)
        t_rows[j] = t[j]
        q_f_prev = q_f1
    return n, DONE
