"""Method M over a stretch of quiet steps: ``step_m`` n times in one compiled call.

The trial loop's fast path (``MController.run_stretch``): per step the force field at
the previous step's q_f, ``step_m`` (the same compiled step ``MController.step`` runs,
so the same numbers), the stop rules of ``server.intent.stretch`` (the cursor's, the
field's, the task's times) and one ``state`` row with its time written into the
caller's block. See ``server.intent.stretch`` for ``watch``, ``cols``
and the returned ``(k, status)``.

Numba's on-disk cache (``cache=True``) is keyed by this file only: after a change to
what it compiles in (``step_m`` and ``_layout``, ``server.intent.stretch``, the field),
delete ``server/kernels/__pycache__/_m_stretch.*.nb[ci]`` (``tests/kernels/
test_m_stretch.py`` fails while the stretch and ``MController.step`` disagree).
"""

from __future__ import annotations

from numba import njit

from server.intent.stretch import (
    DONE,
    N_SIG,
    S_A_EXT,
    S_A_FLEX,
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

from ._layout import O_A, O_D, O_K, O_TAU_F, O_TAU_R, ST_DQ_F, ST_DQ_R, ST_Q_F, ST_Q_R
from ._m_kernel import step_m


@njit(cache=True, nogil=True)
def run_m_stretch(st, c0, c1, p, geom, act, joint, lim, opts, delay, out, n, q_f_prev, watch,
                  field, rows, template, cols, sig, t, t_rows):  # fmt: skip
    """Up to ``n`` steps of ``st`` in place (``out``: the last step's outputs, N_OUT;
    ``sig`` (N_SIG,): the last step's signals in ``StepSignals``' order, layout S_*, so
    the caller builds them from one ``tolist``); ``q_f_prev`` [rad]: the cursor the
    first step's field sees; ``t`` (>= n,) the steps' session times [s]. Rows into
    ``rows`` (>= n, c), their times into ``t_rows`` (>= n,). Returns (k, status)
    (``server.intent.stretch``).

    M's compiled step never raises, so a stretch never bails: a non-finite state is
    stepped as the per-step path steps it, and the task's stop catches its cursor."""
    task = watch[W_TASK] != 0.0
    paused_s = watch[W_PAUSED_S]
    prev_tt = watch[W_T_LAST]
    for j in range(n):
        stop = False
        if task:  # the task's time rules at this step's task time
            tt = t[j] - paused_s
            stop = time_stop(tt, prev_tt, watch)
            prev_tt = tt
        tau = stretch_torque_nm(q_f_prev, watch, field)
        step_m(st, tau, c0, c1, p, geom, act, joint, lim, opts, delay, out)
        q_f = st[ST_Q_F]
        sig[S_Q_R] = st[ST_Q_R]
        sig[S_DQ_R] = st[ST_DQ_R]
        sig[S_Q_F] = q_f
        sig[S_DQ_F] = st[ST_DQ_F]
        sig[S_TAU_R] = out[O_TAU_R]
        sig[S_TAU_F] = out[O_TAU_F]
        sig[S_TAU_EXT] = tau
        sig[S_K] = out[O_K]
        sig[S_D] = out[O_D]
        sig[S_A_EXT] = out[O_A]
        sig[S_A_FLEX] = out[O_A + 1]
        if stop or stretch_stop(q_f, tau, watch):
            return j + 1, STOP
        write_stretch_row(rows, j, template, cols, sig, N_SIG)
        t_rows[j] = t[j]
        q_f_prev = q_f
    return n, DONE
