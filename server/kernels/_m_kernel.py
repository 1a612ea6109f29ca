"""Compiled (numba) simulation of method M: the same step as ``server.intent.m_step``.

The equations are not written here: every element (activation, geometry, the MTU's
backward-Euler step, the joint mapping, soft limits, gravity, the impedance law,
the plant) is the ``register_jitable`` function of its own module, compiled inline.
This file only orders them (the time levels of ``server.intent._m_step``) and
loops without allocating. M and g come from ``JointCoefficients`` (fitted to the
Pinocchio model, equal to ~1e-12), not from Pinocchio calls.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from server.control import force_field_torque_nm
from server.dynamics import COEF_INERTIA, gravity_torque_sc_nm, soft_limit_torque_nm
from server.mtu import (
    STATUS_NOT_CONVERGED,
    activation_step,
    delay_step,
    joint_impedance2,
    mtu_kinematics,
    mtu_kinematics_sc,
)
from server.mtu import equations as eq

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
    N_OUT,
    N_STATE,
    O_A,
    O_D,
    O_D_M,
    O_D_T,
    O_D_VIOL,
    O_DDQ_R,
    O_DQ_F,
    O_DQ_R,
    O_E,
    O_F_CE,
    O_F_MTU,
    O_F_PEE,
    O_F_SDE,
    O_F_SEE,
    O_FALLBACK,
    O_K,
    O_K_FORCE,
    O_K_M,
    O_K_MTU,
    O_K_T,
    O_K_VIOL,
    O_L_CE,
    O_L_MTU,
    O_NEWTON_FAIL,
    O_Q_F,
    O_Q_R,
    O_R,
    O_T,
    O_TAU_EXT,
    O_TAU_F,
    O_TAU_R,
    O_TENDON_STRAIN,
    OPT_CLAMP,
    OPT_DT,
    OPT_GRAVITY,
    OPT_K_MIN,
    ST_COS_Q_F,
    ST_COS_Q_R,
    ST_DELAY_POS,
    ST_DQ_F,
    ST_DQ_R,
    ST_E,
    ST_L_CE,
    ST_Q_F,
    ST_Q_R,
    ST_SIN_Q_F,
    ST_SIN_Q_R,
    ST_T,
    ST_U1,
    ST_U2,
    ST_V,
    ST_V_PREV,
)

_I_L_SEE0 = 13  # index of l_see0 in the MTU parameter vector


@njit(cache=True, nogil=True)
def init_state(st, q0, e0, e1, p, geom, act, delay):
    """Fill ``st`` with the rest state at q0 under inputs (e0, e1). Returns ok (bool).

    delay: (2, d) buffer of the electromechanical delay lines, filled with the input.
    """
    st[:] = 0.0
    st[ST_Q_R] = q0
    st[ST_Q_F] = q0
    st[ST_SIN_Q_R] = st[ST_SIN_Q_F] = math.sin(q0)
    st[ST_COS_Q_R] = st[ST_COS_Q_F] = math.cos(q0)
    st[ST_E] = e0
    st[ST_E + 1] = e1
    ok = True
    for i in range(2):
        e = e0 if i == 0 else e1
        for j in range(delay.shape[1]):
            delay[i, j] = e
        a, _, _ = activation_step(e, e, e, act)
        l_mtu, _, _ = mtu_kinematics(q0, geom[i, 0], geom[i, 1], geom[i, 2])
        l_ce, found = eq.equilibrium_l_ce(l_mtu, a, p[i])
        ok = ok and found
        st[ST_L_CE + i] = l_ce
        st[ST_U1 + i] = e
        st[ST_U2 + i] = e
    return ok


@njit(cache=True, nogil=True, inline="always")
def _mtu_update(i, st, c, p, geom, act, delay, pos, dq_r, dt, clamp, out, tol_m):
    """Activation, geometry and contraction of MTU i; returns its joint-space inputs."""
    e = st[ST_E + i]
    new_pos = pos
    if delay.shape[1] > 0:
        e, new_pos = delay_step(delay[i], pos, e)
    a, u1, u2 = activation_step(e, st[ST_U1 + i], st[ST_U2 + i], act)
    st[ST_U1 + i] = u1
    st[ST_U2 + i] = u2
    l_mtu, r, dr = mtu_kinematics_sc(
        st[ST_SIN_Q_R], st[ST_COS_Q_R], geom[i, 0], geom[i, 1], geom[i, 2]
    )
    s = eq.be_step_tol(
        st[ST_L_CE + i], st[ST_V + i], st[ST_V_PREV + i], l_mtu, r * dq_r, a, dt, c, clamp, tol_m
    )
    st[ST_V_PREV + i] = st[ST_V + i]
    st[ST_L_CE + i] = s[eq.B_L_CE]
    st[ST_V + i] = s[eq.B_V]
    f = s[eq.B_F_SEE] + s[eq.B_F_SDE]
    fail = 1 if int(s[eq.B_STATUS]) & STATUS_NOT_CONVERGED else 0
    out[O_E + i] = st[ST_E + i]
    out[O_A + i] = a
    out[O_L_CE + i] = s[eq.B_L_CE]
    out[O_L_MTU + i] = l_mtu
    out[O_F_CE + i] = s[eq.B_F_CE]
    out[O_F_PEE + i] = s[eq.B_F_PEE]
    out[O_F_SEE + i] = s[eq.B_F_SEE]
    out[O_F_SDE + i] = s[eq.B_F_SDE]
    out[O_F_MTU + i] = f
    out[O_K_M + i] = s[eq.B_K_M]
    out[O_K_T + i] = s[eq.B_K_T]
    out[O_D_M + i] = s[eq.B_D_M]
    out[O_D_T + i] = s[eq.B_D_T]
    out[O_R + i] = r
    l_see0 = p[i, _I_L_SEE0]
    out[O_TENDON_STRAIN + i] = (l_mtu - s[eq.B_L_CE] - l_see0) / l_see0
    return f, r, dr, s[eq.B_K_MTU], s[eq.B_D_MTU], s[eq.B_N_FALLBACK], fail, new_pos


@njit(cache=True, nogil=True)
def step_m(st, tau_ext, c0, c1, p, geom, act, joint, lim, opts, delay, out):
    """Advance ``st`` by one step in place; write the step's signals into ``out`` (N_OUT)."""
    step_m_tol(st, tau_ext, c0, c1, p, geom, act, joint, lim, opts, delay, out, eq.BE_TOL_M)


@njit(cache=True, nogil=True, inline="always")
def step_m_tol(st, tau_ext, c0, c1, p, geom, act, joint, lim, opts, delay, out, tol_m):
    """``step_m`` with the MTUs' Newton stopping at updates below ``tol_m`` [m]
    (``server.mtu.equations.be_step_tol``; ``step_m`` is ``BE_TOL_M``)."""
    dt = opts[OPT_DT]
    clamp = opts[OPT_CLAMP] != 0.0
    q_r = st[ST_Q_R]
    dq_r = st[ST_DQ_R]
    pos = int(st[ST_DELAY_POS])
    f0, r0, dr0, k0, d0, fb0, fail0, _ = _mtu_update(
        0, st, c0, p, geom, act, delay, pos, dq_r, dt, clamp, out, tol_m
    )
    f1, r1, dr1, k1, d1, fb1, fail1, new_pos = _mtu_update(
        1, st, c1, p, geom, act, delay, pos, dq_r, dt, clamp, out, tol_m
    )
    st[ST_DELAY_POS] = new_pos

    tau_r, k, d, _, _, kv, dv = joint_impedance2(
        f0, r0, dr0, k0, d0, f1, r1, dr1, k1, d1, opts[OPT_K_MIN]
    )
    m = joint[COEF_INERTIA]
    g_r = gravity_torque_sc_nm(st[ST_SIN_Q_R], st[ST_COS_Q_R], joint)
    tau_in = tau_r + soft_limit_torque_nm(q_r, dq_r, lim)
    if opts[OPT_GRAVITY] == 0.0:
        tau_in += g_r
    ddq_r = (tau_in - g_r) / m
    dq_r1 = dq_r + dt * ddq_r
    q_r1 = q_r + dt * dq_r1

    s_r1 = math.sin(q_r1)
    c_r1 = math.cos(q_r1)
    q_f = st[ST_Q_F]
    dq_f = st[ST_DQ_F]
    g_r1 = gravity_torque_sc_nm(s_r1, c_r1, joint)
    tau_f = m * ddq_r + k * (q_r1 - q_f) + d * (dq_r1 - dq_f) + g_r1
    tau_lim_f = soft_limit_torque_nm(q_f, dq_f, lim)
    g_f = gravity_torque_sc_nm(st[ST_SIN_Q_F], st[ST_COS_Q_F], joint)
    ddq_f = (tau_f + tau_ext + tau_lim_f - g_f) / m
    dq_f1 = dq_f + dt * ddq_f
    q_f1 = q_f + dt * dq_f1
    st[ST_SIN_Q_R] = s_r1
    st[ST_COS_Q_R] = c_r1
    st[ST_SIN_Q_F] = math.sin(q_f1)
    st[ST_COS_Q_F] = math.cos(q_f1)

    st[ST_T] += dt
    st[ST_Q_R] = q_r1
    st[ST_DQ_R] = dq_r1
    st[ST_Q_F] = q_f1
    st[ST_DQ_F] = dq_f1

    out[O_T] = st[ST_T]
    out[O_Q_R] = q_r1
    out[O_DQ_R] = dq_r1
    out[O_DDQ_R] = ddq_r
    out[O_Q_F] = q_f1
    out[O_DQ_F] = dq_f1
    out[O_TAU_R] = tau_r
    out[O_K] = k
    out[O_K_FORCE] = f0 * dr0 + f1 * dr1
    out[O_K_MTU] = k0 * r0 * r0 + k1 * r1 * r1
    out[O_D] = d
    out[O_TAU_F] = tau_f
    out[O_TAU_EXT] = tau_ext
    out[O_K_VIOL] = kv
    out[O_D_VIOL] = dv
    out[O_FALLBACK] = fb0 + fb1
    out[O_NEWTON_FAIL] = fail0 + fail1


@njit(cache=True, nogil=True)
def _run(e_rows, steps_per_row, tau_ext, field_on, target, start, field, q0, p, geom, act,
         joint, lim, opts, delay_steps):  # fmt: skip
    """Run from rest under a given tau_ext per step or, with ``field_on``, the force
    field's torque at the plant state before each step. Returns (out, ok)."""
    n = e_rows.shape[0] * steps_per_row
    out = np.empty((N_OUT, n))  # signal-major: see _rows
    st = np.empty(N_STATE)
    delay = np.empty((2, delay_steps))
    ok = init_state(st, q0, e_rows[0, 0], e_rows[0, 1], p, geom, act, delay)
    c0 = eq.derive(p[0])
    c1 = eq.derive(p[1])
    j = 0
    for row in range(e_rows.shape[0]):
        st[ST_E] = e_rows[row, 0]
        st[ST_E + 1] = e_rows[row, 1]
        for _ in range(steps_per_row):
            if field_on:
                tau = force_field_torque_nm(st[ST_Q_F], target, start, field)
            else:
                tau = tau_ext[j]
            step_m(st, tau, c0, c1, p, geom, act, joint, lim, opts, delay, out[:, j])
            j += 1
    return out, ok


@njit(cache=True, nogil=True)
def simulate_m(e_rows, steps_per_row, tau_ext, q0, p, geom, act, joint, lim, opts, delay_steps):
    """Run from rest: e_rows (k, 2) held for ``steps_per_row`` steps each; tau_ext
    (k * steps_per_row,) [N·m]. Returns (out (N_OUT, n), ok)."""
    field = np.zeros(1)
    return _run(e_rows, steps_per_row, tau_ext, False, 0.0, 0.0, field, q0, p, geom, act,
                joint, lim, opts, delay_steps)  # fmt: skip


@njit(cache=True, nogil=True)
def simulate_m_field(
    e_rows, steps_per_row, target, start, field, q0, p, geom, act, joint, lim, opts, delay_steps
):
    """As ``simulate_m`` with tau_ext from a force field (``ForceField.as_array()``)
    acting on the plant: tau_ext(q_f) is evaluated at the plant state before each step."""
    tau = np.zeros(1)
    return _run(e_rows, steps_per_row, tau, True, target, start, field, q0, p, geom, act,
                joint, lim, opts, delay_steps)  # fmt: skip


@njit(cache=True, nogil=True)
def cost_m(
    e_rows, q_target, trial_start, steps_per_row, p, geom, act, joint, lim, opts, delay_steps,
    tol_m,
):  # fmt: skip
    """Training cost pieces over many trials, no force field, nothing stored.

    e_rows (k, 2) normalised inputs at the feature rate; q_target (k,) measured angle
    [rad] at the same instants; trial_start (n_trials + 1,) row offsets. Each trial
    starts at rest at its first target angle. The simulated q_f and q_r are compared
    with q_target at the end of each row's hold (the instant the next feature
    arrives). ``tol_m``: the MTUs' Newton tolerance [m] (``step_m_tol``). Returns the
    ``C_*`` vector; stops early on a non-finite state.
    """
    res = np.zeros(N_COST)
    st = np.empty(N_STATE)
    out = np.empty(N_OUT)
    delay = np.empty((2, delay_steps))
    c0 = eq.derive(p[0])
    c1 = eq.derive(p[1])
    for tr in range(trial_start.shape[0] - 1):
        r0 = trial_start[tr]
        r1 = trial_start[tr + 1]
        if r1 <= r0:
            continue
        if not init_state(st, q_target[r0], e_rows[r0, 0], e_rows[r0, 1], p, geom, act, delay):
            res[C_NO_EQUILIBRIUM] += 1
            return res
        for row in range(r0, r1):
            st[ST_E] = e_rows[row, 0]
            st[ST_E + 1] = e_rows[row, 1]
            for _ in range(steps_per_row):
                step_m_tol(st, 0.0, c0, c1, p, geom, act, joint, lim, opts, delay, out, tol_m)
                res[C_K_VIOL] += out[O_K_VIOL]
                res[C_D_VIOL] += out[O_D_VIOL]
                res[C_FALLBACK] += out[O_FALLBACK]
                res[C_NEWTON_FAIL] += out[O_NEWTON_FAIL]
                for i in range(2):
                    if out[O_TENDON_STRAIN + i] > res[C_MAX_TENDON_STRAIN]:
                        res[C_MAX_TENDON_STRAIN] = out[O_TENDON_STRAIN + i]
                a = abs(out[O_TAU_F])
                if a > res[C_MAX_ABS_TAU_F]:
                    res[C_MAX_ABS_TAU_F] = a
            ef = st[ST_Q_F] - q_target[row]
            er = st[ST_Q_R] - q_target[row]
            if not (math.isfinite(ef) and math.isfinite(er)):
                res[C_NONFINITE] = 1.0
                return res
            res[C_SSE_QF] += ef * ef
            res[C_SSE_QR] += er * er
            res[C_N] += 1.0
    return res
