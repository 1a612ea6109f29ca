"""The training cost with trials in lock-step: one lane per trial, vectorised over lanes.

``cost_m`` simulates one trial after the other; each 1 ms step is a chain of
dependent transcendental calls, so one trial's step cannot go much below ~1 µs
(docs/kernels.md). The training cost simulates ~20 independent trials with the same
parameters: here they advance together, the state a structure of arrays over lanes
(``_lane_mtu``'s layouts), and every stage of a step is a loop over lanes without calls,
which LLVM vectorises (4 doubles per instruction) with the branch-free math of
``_vmath``. What each lane computes is ``step_m`` and ``be_step_c``: the same
equations (copies by ``_vm_equations.vm``), in the same order:

- the backward-Euler step's first Newton evaluation is done for all lanes
  (``_lane_mtu.mtu_first``, a flattened branch-free copy of the equations); a lane
  whose Newton update is already below the tolerance (nearly every step) finishes
  there exactly as ``be_step_c`` does after one evaluation; any other lane (more
  Newton iterations, or a bound of l_CE reached) is redone by the whole ``be_step_c``
  in a scalar loop afterwards, so the result is ``be_step_c``'s either way;
- trials are dealt to lanes in order; a lane whose trial ends takes the next one at
  the row boundary; lanes without a trial are masked (computed, not counted).

The results equal ``cost_m`` up to the transcendental functions (a few 1e-16
relative each) and the order of the sums over trials: tests/kernels/test_lockstep.py.
Requires ``delay_steps == 0`` (the delay line is a ring buffer per lane; the caller
falls back to ``cost_m`` otherwise). ``error_model="numpy"``: a float division by zero
gives inf/NaN instead of raising (a branch to a raise would block vectorisation); a
non-finite state is detected at the row end and rejects the evaluation as before.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from server.dynamics import COEF_INERTIA, gravity_torque_sc_nm, soft_limit_torque_nm
from server.intent import MModel
from server.mtu import STATUS_NOT_CONVERGED, joint_impedance2
from server.mtu import equations as eq

from ._batch import cost_batch
from ._lane_mtu import (
    M_A,
    M_D,
    M_DR,
    M_E,
    M_F,
    M_FAIL,
    M_FB,
    M_K,
    M_L_CE,
    M_L_MTU,
    M_NEED,
    M_R,
    M_STRAIN,
    M_U,
    M_U1,
    M_U2,
    M_V,
    M_V_PREV,
    N_MTU,
    N_SHARED,
    S_COS_Q_F,
    S_COS_Q_R,
    S_DQ_F,
    S_DQ_R,
    S_Q_F,
    S_Q_R,
    S_SIN_Q_F,
    S_SIN_Q_R,
    mtu_first,
)
from ._layout import (
    C_D_VIOL,
    C_FALLBACK,
    C_K_VIOL,
    C_MAX_ABS_TAU_F,
    C_MAX_TENDON_STRAIN,
    C_N,
    C_NEWTON_FAIL,
    C_NO_EQUILIBRIUM,
    C_NONFINITE,
    C_SSE_QF,
    C_SSE_QR,
    N_COST,
    N_STATE,
    OPT_CLAMP,
    OPT_DT,
    OPT_GRAVITY,
    OPT_K_MIN,
    ST_COS_Q_F,
    ST_COS_Q_R,
    ST_DQ_F,
    ST_DQ_R,
    ST_L_CE,
    ST_Q_F,
    ST_Q_R,
    ST_SIN_Q_F,
    ST_SIN_Q_R,
    ST_U1,
    ST_U2,
    ST_V,
    ST_V_PREV,
)
from ._m_kernel import init_state
from ._vm_equations import vm
from ._vmath import vsincos

# the shared equations with _vmath's functions, for the scalar parts (rare lanes, trial
# starts); the vectorised stage is _lane_mtu.mtu_first
_be_step_c = vm(eq.be_step_c)
_init_state = vm(init_state)

_I_L_SEE0 = 13  # index of l_see0 in the MTU parameter vector

_NS = np.uint64(N_SHARED)
_NM = np.uint64(N_MTU)
_NA = np.uint64(N_COST)
_S_Q_R = np.uint64(S_Q_R)
_S_DQ_R = np.uint64(S_DQ_R)
_S_Q_F = np.uint64(S_Q_F)
_S_DQ_F = np.uint64(S_DQ_F)
_S_SIN_Q_R = np.uint64(S_SIN_Q_R)
_S_COS_Q_R = np.uint64(S_COS_Q_R)
_S_SIN_Q_F = np.uint64(S_SIN_Q_F)
_S_COS_Q_F = np.uint64(S_COS_Q_F)
_M_R = np.uint64(M_R)
_M_DR = np.uint64(M_DR)
_M_F = np.uint64(M_F)
_M_K = np.uint64(M_K)
_M_D = np.uint64(M_D)
_M_FB = np.uint64(M_FB)
_M_FAIL = np.uint64(M_FAIL)
_M_STRAIN = np.uint64(M_STRAIN)
# Per-lane accumulators A[lane * N_COST + field] (layout C_* of the cost vector).
_A_K_VIOL = np.uint64(C_K_VIOL)
_A_D_VIOL = np.uint64(C_D_VIOL)
_A_FALLBACK = np.uint64(C_FALLBACK)
_A_NEWTON_FAIL = np.uint64(C_NEWTON_FAIL)
_A_MAX_TENDON_STRAIN = np.uint64(C_MAX_TENDON_STRAIN)
_A_MAX_ABS_TAU_F = np.uint64(C_MAX_ABS_TAU_F)


@njit(cache=True, nogil=True, error_model="numpy")
def _mtu_rest(M, live, c, dt, clamp, n_lanes):
    """The whole ``be_step_c`` for the live lanes marked M_NEED (scalar, rare)."""
    l_see0 = c[eq.C_L_SEE0]
    for k in range(n_lanes):
        b = k * N_MTU
        if M[b + M_NEED] == 0.0 or not live[k]:
            continue
        l_mtu = M[b + M_L_MTU]
        s = _be_step_c(
            M[b + M_L_CE], M[b + M_V], M[b + M_V_PREV], l_mtu, M[b + M_U], M[b + M_A], dt, c,
            clamp,
        )  # fmt: skip
        M[b + M_V_PREV] = M[b + M_V]
        M[b + M_L_CE] = s[eq.B_L_CE]
        M[b + M_V] = s[eq.B_V]
        M[b + M_F] = s[eq.B_F_SEE] + s[eq.B_F_SDE]
        M[b + M_K] = s[eq.B_K_MTU]
        M[b + M_D] = s[eq.B_D_MTU]
        M[b + M_FB] = s[eq.B_N_FALLBACK]
        M[b + M_FAIL] = 1.0 if int(s[eq.B_STATUS]) & STATUS_NOT_CONVERGED else 0.0
        M[b + M_STRAIN] = (l_mtu - s[eq.B_L_CE] - l_see0) / l_see0


@njit(cache=True, nogil=True, error_model="numpy")
def _joint_plant(S, M0, M1, A, live, joint, lim, opts, n_lanes):
    """Joint mapping, intent model, impedance law and plant of ``step_m``; counters."""
    dt = opts[OPT_DT]
    k_min = opts[OPT_K_MIN]
    no_gravity = opts[OPT_GRAVITY] == 0.0
    m = joint[COEF_INERTIA]
    for k in range(np.uint64(n_lanes)):
        # unsigned indices: see _lane_mtu
        kn = k * _NS
        km = k * _NM
        ka = k * _NA
        q_r = S[kn + _S_Q_R]
        dq_r = S[kn + _S_DQ_R]
        r0 = M0[km + _M_R]
        r1 = M1[km + _M_R]
        tau_r, kk, d, _, _, kv, dv = joint_impedance2(
            M0[km + _M_F], r0, M0[km + _M_DR], M0[km + _M_K], M0[km + _M_D],
            M1[km + _M_F], r1, M1[km + _M_DR], M1[km + _M_K], M1[km + _M_D], k_min,
        )  # fmt: skip
        g_r = gravity_torque_sc_nm(S[kn + _S_SIN_Q_R], S[kn + _S_COS_Q_R], joint)
        tau_in = tau_r + soft_limit_torque_nm(q_r, dq_r, lim)
        if no_gravity:
            tau_in += g_r
        ddq_r = (tau_in - g_r) / m
        dq_r1 = dq_r + dt * ddq_r
        q_r1 = q_r + dt * dq_r1
        s_r1, c_r1 = vsincos(q_r1)
        q_f = S[kn + _S_Q_F]
        dq_f = S[kn + _S_DQ_F]
        g_r1 = gravity_torque_sc_nm(s_r1, c_r1, joint)
        tau_f = m * ddq_r + kk * (q_r1 - q_f) + d * (dq_r1 - dq_f) + g_r1
        tau_lim_f = soft_limit_torque_nm(q_f, dq_f, lim)
        g_f = gravity_torque_sc_nm(S[kn + _S_SIN_Q_F], S[kn + _S_COS_Q_F], joint)
        ddq_f = (tau_f + 0.0 + tau_lim_f - g_f) / m
        dq_f1 = dq_f + dt * ddq_f
        q_f1 = q_f + dt * dq_f1
        s_f1, c_f1 = vsincos(q_f1)
        S[kn + _S_SIN_Q_R] = s_r1
        S[kn + _S_COS_Q_R] = c_r1
        S[kn + _S_SIN_Q_F] = s_f1
        S[kn + _S_COS_Q_F] = c_f1
        S[kn + _S_Q_R] = q_r1
        S[kn + _S_DQ_R] = dq_r1
        S[kn + _S_Q_F] = q_f1
        S[kn + _S_DQ_F] = dq_f1
        on = live[k]
        strain = max(M0[km + _M_STRAIN], M1[km + _M_STRAIN])
        a_tau = abs(tau_f)
        A[ka + _A_K_VIOL] += 1.0 if (on and kv != 0) else 0.0
        A[ka + _A_D_VIOL] += 1.0 if (on and dv != 0) else 0.0
        A[ka + _A_FALLBACK] += (M0[km + _M_FB] + M1[km + _M_FB]) if on else 0.0
        A[ka + _A_NEWTON_FAIL] += (M0[km + _M_FAIL] + M1[km + _M_FAIL]) if on else 0.0
        if on and strain > A[ka + _A_MAX_TENDON_STRAIN]:
            A[ka + _A_MAX_TENDON_STRAIN] = strain
        if on and a_tau > A[ka + _A_MAX_ABS_TAU_F]:
            A[ka + _A_MAX_ABS_TAU_F] = a_tau


@njit(cache=True, nogil=True)
def _start_trial(S, M0, M1, k, q0, e0, e1, p, geom, act, st, delay):
    """Lane k at rest at q0 under (e0, e1) (``init_state``); returns ok."""
    ok = _init_state(st, q0, e0, e1, p, geom, act, delay)
    b = k * N_SHARED
    S[b + S_Q_R] = st[ST_Q_R]
    S[b + S_DQ_R] = st[ST_DQ_R]
    S[b + S_Q_F] = st[ST_Q_F]
    S[b + S_DQ_F] = st[ST_DQ_F]
    S[b + S_SIN_Q_R] = st[ST_SIN_Q_R]
    S[b + S_COS_Q_R] = st[ST_COS_Q_R]
    S[b + S_SIN_Q_F] = st[ST_SIN_Q_F]
    S[b + S_COS_Q_F] = st[ST_COS_Q_F]
    for i in range(2):
        M = M0 if i == 0 else M1
        bm = k * N_MTU
        M[bm + M_L_CE] = st[ST_L_CE + i]
        M[bm + M_V] = st[ST_V + i]
        M[bm + M_V_PREV] = st[ST_V_PREV + i]
        M[bm + M_U1] = st[ST_U1 + i]
        M[bm + M_U2] = st[ST_U2 + i]
    return ok


@njit(cache=True, nogil=True, error_model="numpy")
def cost_m_lockstep(
    e_rows, q_target, trial_start, steps_per_row, p, geom, act, joint, lim, opts, n_lanes
):
    """``cost_m`` (same arguments but ``delay_steps``; same ``C_*`` result) with up to
    ``n_lanes`` trials in lock-step (lanes beyond the trials are masked padding)."""
    n_tr = trial_start.shape[0] - 1
    res = np.zeros(N_COST)
    S = np.zeros(n_lanes * N_SHARED)
    M0 = np.zeros(n_lanes * N_MTU)
    M1 = np.zeros(n_lanes * N_MTU)
    A = np.zeros(n_lanes * N_COST)
    live = np.zeros(n_lanes, dtype=np.bool_)
    row = np.zeros(n_lanes, dtype=np.int64)
    end = np.zeros(n_lanes, dtype=np.int64)
    st = np.empty(N_STATE)
    delay = np.empty((2, 0))
    c0 = eq.derive(p[0])
    c1 = eq.derive(p[1])
    dt = opts[OPT_DT]
    clamp = opts[OPT_CLAMP] != 0.0
    nxt = 0  # next trial to deal
    for k in range(n_lanes):
        while nxt < n_tr and trial_start[nxt + 1] <= trial_start[nxt]:
            nxt += 1  # empty trials
        if nxt < n_tr:
            r0 = trial_start[nxt]
            if not _start_trial(S, M0, M1, k, q_target[r0], e_rows[r0, 0], e_rows[r0, 1], p,
                                geom, act, st, delay):  # fmt: skip
                res[C_NO_EQUILIBRIUM] += 1
                return res
            live[k] = True
            row[k] = r0
            end[k] = trial_start[nxt + 1]
            nxt += 1
        elif k > 0:  # padding: a finite copy of lane 0, never counted
            for f in range(N_SHARED):
                S[k * N_SHARED + f] = S[f]
            for f in range(N_MTU):
                M0[k * N_MTU + f] = M0[f]
                M1[k * N_MTU + f] = M1[f]
    n_live = 0
    for k in range(n_lanes):
        n_live += 1 if live[k] else 0
    while n_live > 0:
        for k in range(n_lanes):
            if live[k]:
                M0[k * N_MTU + M_E] = e_rows[row[k], 0]
                M1[k * N_MTU + M_E] = e_rows[row[k], 1]
        for _ in range(steps_per_row):
            mtu_first(0, S, M0, act, c0, geom, dt, clamp, n_lanes)
            mtu_first(1, S, M1, act, c1, geom, dt, clamp, n_lanes)
            _mtu_rest(M0, live, c0, dt, clamp, n_lanes)
            _mtu_rest(M1, live, c1, dt, clamp, n_lanes)
            _joint_plant(S, M0, M1, A, live, joint, lim, opts, n_lanes)
        for k in range(n_lanes):
            if not live[k]:
                continue
            ef = S[k * N_SHARED + S_Q_F] - q_target[row[k]]
            er = S[k * N_SHARED + S_Q_R] - q_target[row[k]]
            if not (math.isfinite(ef) and math.isfinite(er)):
                res[C_NONFINITE] = 1.0
                return res
            A[k * N_COST + C_SSE_QF] += ef * ef
            A[k * N_COST + C_SSE_QR] += er * er
            A[k * N_COST + C_N] += 1.0
            row[k] += 1
            if row[k] < end[k]:
                continue
            while nxt < n_tr and trial_start[nxt + 1] <= trial_start[nxt]:
                nxt += 1
            if nxt < n_tr:
                r0 = trial_start[nxt]
                if not _start_trial(S, M0, M1, k, q_target[r0], e_rows[r0, 0], e_rows[r0, 1],
                                    p, geom, act, st, delay):  # fmt: skip
                    res[C_NO_EQUILIBRIUM] += 1
                    return res
                row[k] = r0
                end[k] = trial_start[nxt + 1]
                nxt += 1
            else:
                live[k] = False
                n_live -= 1
    for k in range(n_lanes):
        for f in range(N_COST):
            if f == C_MAX_TENDON_STRAIN or f == C_MAX_ABS_TAU_F:  # noqa: SIM109 (numba: no tuple membership here)
                res[f] = max(res[f], A[k * N_COST + f])
            else:
                res[f] += A[k * N_COST + f]
    return res


LANE_WIDTH = 4  # doubles per AVX2 vector: lanes are padded to a multiple of it


def lanes_for(n_trials: int) -> int:
    """Lanes for ``n_trials`` trials: all of them in lock-step, padded to a multiple of
    ``LANE_WIDTH`` (the padding lanes are masked; measured in docs/kernels.md)."""
    return max(LANE_WIDTH, -(-int(n_trials) // LANE_WIDTH) * LANE_WIDTH)


def cost_lockstep(
    model: MModel,
    e_rows: NDArray[np.float64],
    q_target_rad: NDArray[np.float64],
    trial_start: NDArray[np.int64],
    steps_per_row: int = 40,
    p: NDArray[np.float64] | None = None,
    lanes: int | None = None,
) -> NDArray[np.float64]:
    """``cost_batch`` with the trials in lock-step (same arguments and ``C_*`` result).

    ``lanes``: trials advanced together (default ``lanes_for`` the number of trials).
    With an electromechanical delay (``delay_steps > 0``) this is ``cost_batch``.
    """
    pp = model.p if p is None else p
    if model.delay_steps > 0:
        return cost_batch(model, e_rows, q_target_rad, trial_start, steps_per_row, pp)
    n = lanes_for(trial_start.shape[0] - 1) if lanes is None else int(lanes)
    if n < 1:
        raise ValueError(f"lanes: must be >= 1, got {lanes}")
    return cost_m_lockstep(
        e_rows, q_target_rad, trial_start, int(steps_per_row), pp, model.geom, model.act,
        model.joint.vector, model.lim, model.options(), n,
    )  # fmt: skip
