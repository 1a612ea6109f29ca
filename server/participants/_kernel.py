"""The body step of a virtual participant as compiled scalar code (numba).

One step (t -> t + dt) of the neural controller and the wrist; the equations are
in the docstring of ``_body``. Everything is a float64 vector: the parameters
``P`` (indices ``P_*``, built by :func:`body_params`), the state ``S`` (indices
``S_*``), the feedback delay line ``ring`` (nd, 4) of (q, dq, q_ref, dq_ref)
and one row ``z`` (5,) of unit normal numbers (4 motor, 1 proprioceptive).
``body_step`` updates ``S`` and ``ring`` in place. It is ``register_jitable``
(readable Python when called from Python) and compiled twice: ``step_jit`` for
the live source (one call per tick) and inside ``run_jit`` for whole recordings.
Both run the same compiled arithmetic, so they give identical numbers.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.extending import register_jitable

from ._individual import Individual, Muscle
from ._muscle import activation_step, f_length, f_passive, f_velocity, srs_step

MIN_FV_MODEL = 0.2  # the inverse model never divides by a near-zero f_V

P_INERTIA, P_K, P_B, P_Q0, P_LIM_HI, P_LIM_LO, P_K_LIM = 0, 1, 2, 3, 4, 5, 6
P_TAU_ACT, P_TAU_DEACT, P_SRS_G, P_SRS_X, P_SRS_RATE, P_URD_W, P_URD_Z = 7, 8, 9, 10, 11, 12, 13
# Muscles: 4 values each (r F_max, lambda0, r/l_opt, r/v_max).
P_FLEX, P_EXT, P_M_FLEX, P_M_EXT = 14, 18, 22, 26
P_M_INERTIA, P_M_K, P_M_B = 30, 31, 32
P_K_FB, P_K_FB_CC, P_B_FB, P_PROP, P_SDN, P_FLOOR = 33, 34, 35, 36, 37, 38
P_RHO, P_SIG, P_COUPLING, P_UMAX, P_URD_CC, P_DT = 39, 40, 41, 42, 43, 44
N_P = 45

S_Q, S_DQ, S_A_FLEX, S_A_EXT, S_X_FLEX, S_X_EXT, S_Q_URD, S_DQ_URD = 0, 1, 2, 3, 4, 5, 6, 7
S_NOISE = 8  # 4 values: OU motor noise (flexor sdn, flexor floor, extensor sdn, extensor floor)
S_U_EXT, S_U_FLEX = 12, 13
N_S = 14


def _muscle_block(m: Muscle) -> list[float]:
    return [m.r_m * m.f_max_n, m.lambda0, m.r_m / m.l_opt_m, m.r_m / m.v_max_m_s]


def body_params(ind: Individual, dt_s: float) -> np.ndarray:
    """The parameter vector P (N_P,) of participant ``ind`` stepped at ``dt_s``."""
    rho = math.exp(-dt_s / ind.noise_tau_s)
    p = [
        ind.inertia_kg_m2,
        ind.stiffness_nm_rad,
        ind.damping_nm_s_rad,
        ind.neutral_rad,
        ind.flexion_limit_rad,
        ind.extension_limit_rad,
        ind.limit_stiffness_nm_rad,
        ind.tau_act_s,
        ind.tau_deact_s,
        ind.srs_gamma,
        ind.srs_range,
        1.0 / ind.srs_tau_s,
        ind.urd_omega_rad_s,
        ind.urd_zeta,
        *_muscle_block(ind.flexor),
        *_muscle_block(ind.extensor),
        *_muscle_block(ind.model_flexor),
        *_muscle_block(ind.model_extensor),
        ind.model_inertia_kg_m2,
        ind.model_stiffness_nm_rad,
        ind.model_damping_nm_s_rad,
        ind.k_fb_nm_rad,
        ind.k_fb_cocontraction_nm_rad,
        ind.b_fb_nm_s_rad,
        ind.proprioceptive_noise_rad,
        ind.sdn_fraction,
        ind.noise_floor,
        rho,
        math.sqrt(1.0 - rho * rho),
        ind.coupling,
        ind.max_drive,
        ind.urd_cocontraction_per_rad,
        dt_s,
    ]
    out = np.asarray(p, dtype=np.float64)
    assert out.shape == (N_P,)
    return out


@register_jitable
def passive_torque(P, k, b, mf, me, q, dq):
    """Passive wrist torque [N m] with tissue stiffness ``k``, damping ``b`` and the
    muscle blocks at ``mf`` (flexor) / ``me`` (extensor) of P: tissue spring-damper,
    linear limit springs beyond the range of motion, the muscles' f_PE."""
    tau = -k * (q - P[P_Q0]) - b * dq
    if q > P[P_LIM_HI]:
        tau -= P[P_K_LIM] * (q - P[P_LIM_HI])
    elif q < P[P_LIM_LO]:
        tau -= P[P_K_LIM] * (q - P[P_LIM_LO])
    tau += P[mf] * f_passive(P[mf + 1] - P[mf + 2] * q)
    tau -= P[me] * f_passive(P[me + 1] + P[me + 2] * q)
    return tau


@register_jitable
def capacity(P, m, sign, q, dq):
    """Torque [N m] of the muscle block at ``m`` at full activation, in the inverse model
    (f_V floored at MIN_FV_MODEL)."""
    fv = f_velocity(-sign * P[m + 3] * dq)
    if fv < MIN_FV_MODEL:
        fv = MIN_FV_MODEL
    return P[m] * f_length(P[m + 1] - sign * P[m + 2] * q) * fv


@register_jitable
def split_torque(tau, tau_cc):
    """(flexor, extensor) torques >= 0 with difference ``tau`` and common part ``tau_cc``."""
    h = math.sqrt(tau_cc * tau_cc + 0.25 * tau * tau)
    return h + 0.5 * tau, h - 0.5 * tau


@register_jitable
def _clip(x, lo, hi):
    return lo if x < lo else (hi if x > hi else x)


@register_jitable
def body_step(S, ring, k, P, q_ff, dq_ff, ddq_ff, q_ref, dq_ref, cc, q_urd_ref, z):
    """Advance S by one step (see module docstring); step index ``k`` picks the delay slot."""
    # --- neural controller (internal model) -------------------------------------------
    i = k % ring.shape[0]
    q_d, dq_d, qr_d, dqr_d = ring[i, 0], ring[i, 1], ring[i, 2], ring[i, 3]
    ring[i, 0], ring[i, 1], ring[i, 2], ring[i, 3] = S[S_Q], S[S_DQ], q_ref, dq_ref
    q_felt = q_d + P[P_PROP] * z[4]
    tau = P[P_M_INERTIA] * ddq_ff - passive_torque(
        P, P[P_M_K], P[P_M_B], P_M_FLEX, P_M_EXT, q_ff, dq_ff
    )
    tau += (P[P_K_FB] + P[P_K_FB_CC] * cc) * (qr_d - q_felt) + P[P_B_FB] * (dqr_d - dq_d)
    cap_f = capacity(P, P_M_FLEX, 1.0, q_ff, dq_ff)
    cap_e = capacity(P, P_M_EXT, -1.0, q_ff, dq_ff)
    c = cc + P[P_URD_CC] * abs(q_urd_ref)
    t_f, t_e = split_torque(tau, c * min(cap_f, cap_e))
    u_f, u_e = t_f / cap_f, t_e / cap_e
    kc = P[P_COUPLING]
    u_f, u_e = (1.0 - kc) * u_f + kc * u_e, (1.0 - kc) * u_e + kc * u_f
    for j in range(4):
        S[S_NOISE + j] = P[P_RHO] * S[S_NOISE + j] + P[P_SIG] * z[j]
    n0, n1, n2, n3 = S[S_NOISE], S[S_NOISE + 1], S[S_NOISE + 2], S[S_NOISE + 3]
    u_f = _clip(u_f * (1.0 + P[P_SDN] * n0) + P[P_FLOOR] * n1, 0.0, P[P_UMAX])
    u_e = _clip(u_e * (1.0 + P[P_SDN] * n2) + P[P_FLOOR] * n3, 0.0, P[P_UMAX])
    # --- the wrist (truth) --------------------------------------------------------------
    dt = P[P_DT]
    a_f = activation_step(S[S_A_FLEX], u_f, dt, P[P_TAU_ACT], P[P_TAU_DEACT])
    a_e = activation_step(S[S_A_EXT], u_e, dt, P[P_TAU_ACT], P[P_TAU_DEACT])
    q, dq = S[S_Q], S[S_DQ]
    rl_f, rl_e = P[P_FLEX + 2], P[P_EXT + 2]
    x_f = srs_step(S[S_X_FLEX], -rl_f * dq, dt, P[P_SRS_RATE], P[P_SRS_X])
    x_e = srs_step(S[S_X_EXT], rl_e * dq, dt, P[P_SRS_RATE], P[P_SRS_X])
    g = P[P_SRS_G]
    f_f = a_f * f_length(P[P_FLEX + 1] - rl_f * q) * (f_velocity(-P[P_FLEX + 3] * dq) + g * x_f)
    f_e = a_e * f_length(P[P_EXT + 1] + rl_e * q) * (f_velocity(P[P_EXT + 3] * dq) + g * x_e)
    tau_w = P[P_FLEX] * f_f - P[P_EXT] * f_e
    tau_w += passive_torque(P, P[P_K], P[P_B], P_FLEX, P_EXT, q, dq)
    dq += dt * tau_w / P[P_INERTIA]
    q += dt * dq
    w, qu, dqu = P[P_URD_W], S[S_Q_URD], S[S_DQ_URD]
    dqu += dt * (w * w * (q_urd_ref - qu) - 2.0 * P[P_URD_Z] * w * dqu)
    S[S_Q_URD] = qu + dt * dqu
    S[S_DQ_URD] = dqu
    S[S_Q], S[S_DQ], S[S_A_FLEX], S[S_A_EXT] = q, dq, a_f, a_e
    S[S_X_FLEX], S[S_X_EXT], S[S_U_EXT], S[S_U_FLEX] = x_f, x_e, u_e, u_f


@njit(cache=True, nogil=True)
def step_jit(S, ring, k, P, q_ff, dq_ff, ddq_ff, q_ref, dq_ref, cc, q_urd_ref, Z, row):
    """``body_step`` with noise row ``Z[row]`` (compiled; one live tick)."""
    body_step(S, ring, k, P, q_ff, dq_ff, ddq_ff, q_ref, dq_ref, cc, q_urd_ref, Z[row])


@njit(cache=True, nogil=True)
def run_jit(S, ring, k0, P, q_ff, dq_ff, ddq_ff, q_ref, dq_ref, cc, q_urd_ref, Z, out):
    """Steps k0 .. k0 + n - 1 over the input arrays (n,); ``out`` (n, 4) receives the state
    at each tick before its step (q, q_urd) and the drives applied in it (ext, flex)."""
    for j in range(q_ref.shape[0]):
        out[j, 0], out[j, 1] = S[S_Q], S[S_Q_URD]
        body_step(
            S,
            ring,
            k0 + j,
            P,
            q_ff[j],
            dq_ff[j],
            ddq_ff[j],
            q_ref[j],
            dq_ref[j],
            cc[j],
            q_urd_ref[j],
            Z[j],
        )
        out[j, 2], out[j, 3] = S[S_U_EXT], S[S_U_FLEX]
