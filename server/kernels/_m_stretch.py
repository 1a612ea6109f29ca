"""Method M over a stretch of quiet steps: ``step_m`` n times in one compiled call.

The trial loop's fast path (``MController.run_stretch``): per step the force field at
the previous step's q_f, ``step_m`` (the same compiled step ``MController.step`` runs,
so the same numbers), the stop rules of ``server.intent.stretch`` (the cursor's, the
field's, the task's times) and one ``state`` row with its time written into the
caller's block. See ``server.intent.stretch`` for ``watch``, ``cols``
and the returned ``(k, status)``.

The call takes M's arrays packed in two (numba unboxes each array argument on every
call, ~0.15 µs each): ``work``, the mutable state, output, signals and delay line
(``MController`` holds views of it), and ``consts``, the model's constant arrays
(``pack_constants``); inside, views of both are the arrays ``step_m`` takes, the same
numbers, C-contiguous as they were.

numba stamps a cached kernel with its own file only, but the cache lives in a folder
named for the digest of every compiled package's sources (``server/__init__.py``), so
a change to any kernel this one compiles in compiles it afresh.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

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

from ._layout import (
    N_OUT,
    N_STATE,
    O_A,
    O_D,
    O_K,
    O_TAU_F,
    O_TAU_R,
    ST_DQ_F,
    ST_DQ_R,
    ST_Q_F,
    ST_Q_R,
)
from ._m_kernel import step_m

__all__ = ["N_WORK", "constant_views", "pack_constants", "run_m_stretch", "work_views"]

# work: the state (N_STATE), the last step's outputs (N_OUT), the last stretch step's
# signals (N_SIG), then the delay line (2, delay_steps) row by row
W_OUT = N_STATE
W_SIG = W_OUT + N_OUT
N_WORK = W_SIG + N_SIG  # without the delay line
_N_HEAD = 11  # consts: 9 offsets (c0 .. opts and the end), p's and geom's columns


def work_views(
    work: NDArray[np.float64], delay_steps: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(state, out, sig, delay) views of ``work`` (N_WORK + 2 * delay_steps,)."""
    delay = work[N_WORK:].reshape((2, delay_steps))
    return work[:W_OUT], work[W_OUT:W_SIG], work[W_SIG:N_WORK], delay


def pack_constants(*arrays: NDArray[np.float64]) -> NDArray[np.float64]:
    """c0, c1, p (2, k), geom (2, 3), act, joint, lim, opts in one float64 vector with
    a header of their offsets (what ``_constants`` takes apart)."""
    assert len(arrays) == 8
    sizes = [a.size for a in arrays]
    offsets = np.cumsum([_N_HEAD, *sizes])
    p, geom = arrays[2], arrays[3]
    head = [*offsets.tolist(), p.shape[1], geom.shape[1]]
    return np.concatenate([np.array(head, dtype=np.float64), *(a.ravel() for a in arrays)])


def constant_views(k: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """(c0, c1, p, geom, act, joint, lim, opts): views of ``pack_constants``' vector, as
    the stretch takes it apart (``_constants``)."""
    o = [int(v) for v in k[:9].tolist()]
    parts = [k[o[i] : o[i + 1]] for i in range(8)]
    parts[2] = parts[2].reshape((2, int(k[9])))
    parts[3] = parts[3].reshape((2, int(k[10])))
    return tuple(parts)


@njit(cache=True, nogil=True, inline="always")
def _constants(k):
    """The views (c0, c1, p, geom, act, joint, lim, opts) of ``pack_constants``' vector."""
    o0, o1, o2, o3 = int(k[0]), int(k[1]), int(k[2]), int(k[3])
    o4, o5, o6, o7, o8 = int(k[4]), int(k[5]), int(k[6]), int(k[7]), int(k[8])
    p = k[o2:o3].reshape((2, int(k[9])))
    geom = k[o3:o4].reshape((2, int(k[10])))
    return k[o0:o1], k[o1:o2], p, geom, k[o4:o5], k[o5:o6], k[o6:o7], k[o7:o8]


@njit(cache=True, nogil=True)
def run_m_stretch(work, consts, n, q_f_prev, watch, field, rows, template, cols, t, t_rows):
    """Up to ``n`` steps of the state in ``work`` in place (``work_views``: the state,
    the last step's outputs N_OUT, ``sig`` (N_SIG,) the last step's signals in
    ``StepSignals``' order, layout S_*, so the caller builds them from one ``tolist``,
    the delay line) under the constants ``consts`` (``pack_constants``); ``q_f_prev``
    [rad]: the cursor the first step's field sees; ``t`` (>= n,) the steps' session
    times [s]. Rows into ``rows`` (>= n, c), their times into ``t_rows`` (>= n,).
    Returns (k, status) (``server.intent.stretch``).

    M's compiled step never raises, so a stretch never bails: a non-finite state is
    stepped as the per-step path steps it, and the task's stop catches its cursor."""
    c0, c1, p, geom, act, joint, lim, opts = _constants(consts)
    st = work[:W_OUT]
    out = work[W_OUT:W_SIG]
    sig = work[W_SIG:N_WORK]
    delay = work[N_WORK:].reshape((2, (work.shape[0] - N_WORK) // 2))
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
