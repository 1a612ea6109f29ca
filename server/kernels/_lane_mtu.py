"""One MTU's activation, geometry and first Newton evaluation in every lane, flattened.

The lock-step kernel's vectorised stage (``_lockstep``). Its loop body must hold no
calls: LLVM does not vectorise a loop with a call in it, declines to inline the
larger equations, and numba's IR inliner fails on ``solve`` ("unsupported op-code
null()", numba 0.68 / Python 3.11). So this one loop body spells out, branch-free,
what these shared functions compute, expression for expression in their order:

- ``server.mtu.activation_step`` (both kinds) and its shape;
- ``server.mtu.mtu_kinematics_sc``;
- ``be_step_c``'s first ``_NV`` Newton iterations, with ``solve`` (``f_isom``,
  ``f_pee``, ``f_see``, ``hill_concentric``, ``hill_eccentric``, ``_coefficients``,
  ``quad_root``) and ``state_from_parts`` at the corrected point, or at the bound
  when the first iterate is a bound of l_CE with the root beyond it (a held CE).

Each branch of those functions is computed and the taken one selected. The copy is
checked against the shared functions (compiled with the same ``_vmath``) lane by
lane in tests/kernels/test_lockstep.py; a change to the equations must be made in
both places (the test fails otherwise).
"""

from __future__ import annotations

import math

import llvmlite.binding as llvm
import numpy as np
from numba import njit

from server.mtu import activation_step
from server.mtu import equations as eq

from ._vmath import vexp, vexpm1, vlog

# The unsigned lane indices of the loops below may wrap as far as LLVM knows; it then
# versions the loop on runtime no-wrap checks, more than its default budget of 16
# allows ("Too many SCEV assumptions"). A process-wide LLVM option, set once at
# import, before anything here is compiled: it only lets more loops vectorise, and
# vectorisation without fastmath does not change a result (no reassociation).
llvm.set_option("impedance-lab", "-vectorize-scev-check-threshold=1000")

# Constants of the shared functions (module constants there, not exported).
_BE_MIN_SLOPE = float(eq.be_step_c.__globals__["BE_MIN_SLOPE"])
_BE_MAX_STEP_REL = float(eq.be_step_c.__globals__["BE_MAX_STEP_REL"])
# Newton iterations done for every lane before the scalar be_step_c takes over a lane
# (measured: docs/kernels.md)
_NV = 3
_AG = activation_step.__globals__
V_KIND = int(_AG["V_KIND"])
V_ALPHA = int(_AG["V_ALPHA"])
V_BETA1 = int(_AG["V_BETA1"])
V_BETA2 = int(_AG["V_BETA2"])
V_C_ACT = int(_AG["V_C_ACT"])
V_C_DEACT = int(_AG["V_C_DEACT"])
V_SHAPE_A = int(_AG["V_SHAPE_A"])
V_A_MIN = int(_AG["V_A_MIN"])
V_INV_EXPM1_A = int(_AG["V_INV_EXPM1_A"])

# Layouts (shared with _lockstep). Flat, lane-major arrays with constant field counts
# and unsigned indices: every access then has one constant stride and a constant
# offset, and LLVM vectorises the loop without runtime alias checks between fields
# (with S[field, lane] it reported "too many memory checks needed", with signed flat
# indices "cannot identify array bounds": numba wraps negative indices).
# Shared lane state S[lane * N_SHARED + field]:
S_Q_R = 0
S_DQ_R = 1
S_Q_F = 2
S_DQ_F = 3
S_SIN_Q_R = 4
S_COS_Q_R = 5
S_SIN_Q_F = 6
S_COS_Q_F = 7
N_SHARED = 8
# One MTU's lanes M[lane * N_MTU + field]: its state, then this step's work values.
M_E = 0
M_L_CE = 1
M_V = 2
M_V_PREV = 3
M_U1 = 4
M_U2 = 5
M_A = 6
M_L_MTU = 7
M_U = 8
M_R = 9
M_DR = 10
M_F = 11
M_K = 12
M_D = 13
M_FB = 14
M_FAIL = 15
M_NEED = 16
M_STRAIN = 17
N_MTU = 18
_NS = np.uint64(N_SHARED)
_NM = np.uint64(N_MTU)


_M_A = np.uint64(M_A)
_M_D = np.uint64(M_D)
_M_DR = np.uint64(M_DR)
_M_E = np.uint64(M_E)
_M_F = np.uint64(M_F)
_M_FAIL = np.uint64(M_FAIL)
_M_FB = np.uint64(M_FB)
_M_K = np.uint64(M_K)
_M_L_CE = np.uint64(M_L_CE)
_M_L_MTU = np.uint64(M_L_MTU)
_M_NEED = np.uint64(M_NEED)
_M_R = np.uint64(M_R)
_M_STRAIN = np.uint64(M_STRAIN)
_M_U = np.uint64(M_U)
_M_U1 = np.uint64(M_U1)
_M_U2 = np.uint64(M_U2)
_M_V = np.uint64(M_V)
_M_V_PREV = np.uint64(M_V_PREV)
_S_COS_Q_R = np.uint64(S_COS_Q_R)
_S_DQ_R = np.uint64(S_DQ_R)
_S_SIN_Q_R = np.uint64(S_SIN_Q_R)


@njit(cache=True, nogil=True, error_model="numpy")
def mtu_first(i, S, M, act, c, geom, dt, clamp, n_lanes):
    """MTU i (its lanes ``M``) in every lane: see the module docstring. ``S`` is read
    only. Lanes converged after the first evaluation are finished (state updated);
    the others get M_NEED = 1 and keep their state."""
    # geometry and activation configuration (loop-invariant)
    g_a = geom[i, 0]
    g_b = geom[i, 1]
    k_geo = geom[i, 2] * g_a * g_b
    first_order = act[V_KIND] != 0.0
    alpha = act[V_ALPHA]
    beta1 = act[V_BETA1]
    beta2 = act[V_BETA2]
    c_act = act[V_C_ACT]
    c_deact = act[V_C_DEACT]
    shape_a = act[V_SHAPE_A]
    a_min = act[V_A_MIN]
    inv_em1 = act[V_INV_EXPM1_A]
    # derived constants of the MTU (c = derive(p))
    fm = c[eq.C_FM]
    inv_fm = c[eq.C_INV_FM]
    l_opt = c[eq.C_LOPT]
    inv_lopt = c[eq.C_INV_LOPT]
    inv_dw_des = c[eq.C_INV_DW_DES]
    inv_dw_asc = c[eq.C_INV_DW_ASC]
    nu_des = c[eq.C_NU_DES]
    nu_asc = c[eq.C_NU_ASC]
    a_rel0_4 = c[eq.C_A_REL0_4]
    b_rel0_7 = c[eq.C_B_REL0_7]
    f_ecc = c[eq.C_F_ECC]
    ecc_k = c[eq.C_ECC_K]
    l_pee0 = c[eq.C_L_PEE0]
    inv_x_pee = c[eq.C_INV_X_PEE]
    nu_pee = c[eq.C_NU_PEE]
    f_pee0 = c[eq.C_F_PEE0]
    l_see0 = c[eq.C_L_SEE0]
    x_nll = c[eq.C_X_NLL]
    inv_x_nll = c[eq.C_INV_X_NLL]
    nu_see = c[eq.C_NU_SEE]
    df_see0 = c[eq.C_DF_SEE0]
    k_l = c[eq.C_K_L]
    dmax = c[eq.C_D_MAX]
    cr = c[eq.C_R]
    c1mr = c[eq.C_1MR]
    lo = eq.CLAMP_LOW_REL * l_opt
    max_step = _BE_MAX_STEP_REL * l_opt
    for k in range(np.uint64(n_lanes)):
        # unsigned indices: numba wraps negative signed ones (a select per access,
        # which LLVM cannot analyse: "cannot identify array bounds")
        kn = k * _NS
        km = k * _NM
        # --- activation_step
        e = M[km + _M_E]
        u1 = M[km + _M_U1]
        u2 = M[km + _M_U2]
        kk = c_act if e > u1 else c_deact
        un_fo = u1 + (e - u1) * kk
        un_bu = alpha * e - beta1 * u1 - beta2 * u2
        un = un_fo if first_order else un_bu
        a = un if shape_a == 0.0 else vexpm1(shape_a * un) * inv_em1
        a = a_min if a < a_min else a
        a = 1.0 if a > 1.0 else a
        M[km + _M_U1] = un
        M[km + _M_U2] = u2 if first_order else u1
        # --- mtu_kinematics_sc
        sin_q = S[kn + _S_SIN_Q_R]
        l_mtu = math.sqrt(g_a * g_a + g_b * g_b - 2.0 * k_geo * sin_q)
        r = -k_geo * S[kn + _S_COS_Q_R] / l_mtu
        dr = (k_geo * sin_q - r * r) / l_mtu
        u = r * S[kn + _S_DQ_R]
        # --- be_step_c: start point
        l_ce = M[km + _M_L_CE]
        v_ce = M[km + _M_V]
        hi = eq.CLAMP_HIGH_REL * (l_mtu - l_see0)
        hi = lo if hi < lo else hi
        l = l_ce + dt * (2.0 * v_ce - M[km + _M_V_PREV])
        if clamp:
            l = min(max(l, lo), hi)
        # Newton iterations of be_step_c, up to _NV for every lane (masked once done);
        # a lane not done after them is redone by the scalar be_step_c (M_NEED)
        l_it = l
        done = False
        r_l = l_ce
        r_v = v_ce
        r_f = 0.0
        r_k = 0.0
        r_d = 0.0
        r_fb = False
        for _it in range(_NV):
            l = l_it
            # --- solve(l, l_mtu, u, a, c): f_isom
            x = l * inv_lopt - 1.0
            pos = x > 0.0
            nu = nu_des if pos else nu_asc
            t = vexp(nu * vlog(x * inv_dw_des if pos else -x * inv_dw_asc))
            fi = vexp(-t)
            dfi = -fi * nu * t * inv_lopt / x
            fi = 1.0 if x == 0.0 else fi
            dfi = 0.0 if x == 0.0 else dfi
            # f_pee
            xp = l - l_pee0
            fp = f_pee0 * vexp(nu_pee * vlog(xp * inv_x_pee))
            kp = nu_pee * fp / xp
            fp = 0.0 if xp <= 0.0 else fp
            kp = 0.0 if xp <= 0.0 else kp
            # f_see
            xs = (l_mtu - l) - l_see0
            fs_nl = df_see0 * vexp(nu_see * vlog(xs * inv_x_nll))
            ks_nl = nu_see * fs_nl / xs
            lin = not (xs < x_nll)
            fs = df_see0 + k_l * (xs - x_nll) if lin else fs_nl
            ks = k_l if lin else ks_nl
            fs = 0.0 if xs <= 0.0 else fs
            ks = 0.0 if xs <= 0.0 else ks
            # branch-independent terms
            m = cr + c1mr * (a * fi + fp * inv_fm)
            dm = c1mr * (a * dfi + kp * inv_fm)
            ee = fs - fp - fm * a * fi
            de = -ks - kp - fm * a * dfi
            # hill_concentric
            hk = a_rel0_4 * (1.0 + 3.0 * a)
            hb = b_rel0_7 * (3.0 + 4.0 * a)
            asc = l < l_opt
            aa_c = hk if asc else hk * fi
            da_c = 0.0 if asc else hk * dfi
            bb_c = hb
            db_c = 0.0
            # _coefficients, concentric
            g = dmax * c1mr
            fpn = fp * inv_fm
            d0 = l_opt * dmax * bb_c * m
            dd0_c = l_opt * dmax * (db_c * m + bb_c * dm)
            c2_c = dmax * cr - g * (aa_c - fpn)
            dc2_c = -g * (da_c - kp * inv_fm)
            c1_c = -c2_c * u - d0 - fs + fp - fm * aa_c
            c0_c = d0 * u + l_opt * bb_c * ee
            dc0_c = dd0_c * u + l_opt * (db_c * ee + bb_c * de)
            # quad_root, concentric
            disc = c1_c * c1_c - 4.0 * c2_c * c0_c
            sq = math.sqrt(disc)
            use_a = c1_c <= 0.0
            den = sq - c1_c
            vq = 2.0 * c0_c / den if use_a else -(c1_c + sq) / (2.0 * c2_c)
            fb_c = disc < 0.0 or (den == 0.0 if use_a else c2_c == 0.0)
            v_c = 0.0 if fb_c else vq
            qv_c = 0.0 if fb_c else -sq
            ecc = (c1_c < 0.0 and c0_c > 0.0 and disc >= 0.0) or v_c > 0.0
            # hill_eccentric
            hx = a * fi
            hdx = a * dfi
            iy = 1.0 / (hx + aa_c)
            dy = hdx + da_c
            hke = bb_c * ecc_k * iy
            aa_e = -f_ecc * hx
            da_e = -f_ecc * hdx
            bb_e = hke * hx
            db_e = hke * (hdx - hx * dy * iy)
            # _coefficients, eccentric
            d0e = l_opt * dmax * bb_e * m
            dd0_e = l_opt * dmax * (db_e * m + bb_e * dm)
            c2_e = dmax * cr - g * (aa_e - fpn)
            dc2_e = -g * (da_e - kp * inv_fm)
            c1_e = -c2_e * u - d0e - fs + fp - fm * aa_e
            c0_e = d0e * u + l_opt * bb_e * ee
            dc0_e = dd0_e * u + l_opt * (db_e * ee + bb_e * de)
            # quad_root, eccentric
            disc_e = c1_e * c1_e - 4.0 * c2_e * c0_e
            sq_e = math.sqrt(disc_e)
            use_b = c1_e >= 0.0
            den_e = -c1_e - sq_e
            vq_e = 2.0 * c0_e / den_e if use_b else (sq_e - c1_e) / (2.0 * c2_e)
            fb_e = disc_e < 0.0 or (den_e == 0.0 if use_b else c2_e == 0.0)
            v_e = 0.0 if fb_e else vq_e
            qv_e = 0.0 if fb_e else sq_e
            # the branch solve takes
            degenerate = ecc and hx <= 0.0  # F_isom underflow: v = 0, fallback
            v = v_e if ecc else v_c
            qv = qv_e if ecc else qv_c
            fb = fb_e if ecc else fb_c
            aa = aa_e if ecc else aa_c
            da = da_e if ecc else da_c
            bb = bb_e if ecc else bb_c
            db = db_e if ecc else db_c
            dc2 = dc2_e if ecc else dc2_c
            dd0 = dd0_e if ecc else dd0_c
            dc0 = dc0_e if ecc else dc0_c
            v = 0.0 if degenerate else v
            fb = True if degenerate else fb
            aa = aa_c if degenerate else aa
            da = da_c if degenerate else da
            bb = bb_c if degenerate else bb
            db = db_c if degenerate else db
            dc1 = -dc2 * u - dd0 + ks + kp - fm * da
            j = -((dc2 * v + dc1) * v + dc0) / qv
            j = 0.0 if fb else j
            # --- be_step_c: the first Newton update and its convergence test
            gp = 1.0 - dt * j
            gp = _BE_MIN_SLOPE if gp < _BE_MIN_SLOPE else gp
            step = (l_ce + dt * v - l) / gp
            hit = clamp and ((l >= hi and step > 0.0) or (l <= lo and step < 0.0))
            conv = (not hit) and abs(step) < eq.BE_TOL_M
            dl = step
            v = v if fb else v + j * dl
            # --- state_from_parts at the corrected point
            fi2 = fi + dfi * dl
            fp2 = fp + kp * dl
            fs2 = fs - ks * dl
            aa2 = aa + da * dl
            bb2 = bb + db * dl
            sx = a * fi2
            ilb = 1.0 / (l_opt * bb2)
            iw = 1.0 / (1.0 - v * ilb)
            f_ce = fm * ((sx + aa2) * iw - aa2)
            dw = v * db * l_opt * ilb * ilb
            k_m = fm * ((a * dfi + da) * iw - (sx + aa2) * dw * iw * iw - da) + kp
            d_m = fm * (sx + aa2) * iw * iw * ilb
            d_t = dmax * (c1mr * (f_ce + fp2) * inv_fm + cr)
            f_sde = d_t * (u - v)
            sk = k_m + ks
            k_mtu = 0.0 if sk == 0.0 else k_m * ks / sk
            sd = d_m + d_t
            d_mtu = 0.0 if sd == 0.0 else d_m * d_t / sd
            l = l + dl
            if clamp:
                l = min(max(l, lo), hi)
            # --- be_step_c when the first iterate is a bound with the root beyond it: the
            # bound is the solution, at the realised rate, uncorrected (fallback 0)
            vh = (l_it - l_ce) / dt
            ecc_h = vh > 0.0 and hx > 0.0
            aa_h = aa_e if ecc_h else aa_c
            da_h = da_e if ecc_h else da_c
            bb_h = bb_e if ecc_h else bb_c
            db_h = db_e if ecc_h else db_c
            ilb_h = 1.0 / (l_opt * bb_h)
            iw_h = 1.0 / (1.0 - vh * ilb_h)
            f_ce_h = fm * ((hx + aa_h) * iw_h - aa_h)
            dw_h = vh * db_h * l_opt * ilb_h * ilb_h
            k_m_h = fm * ((a * dfi + da_h) * iw_h - (hx + aa_h) * dw_h * iw_h * iw_h - da_h) + kp
            d_m_h = fm * (hx + aa_h) * iw_h * iw_h * ilb_h
            d_t_h = dmax * (c1mr * (f_ce_h + fp) * inv_fm + cr)
            f_sde_h = d_t_h * (u - vh)
            sk_h = k_m_h + ks
            sd_h = d_m_h + d_t_h
            if hit:
                l = l_it
                v = vh
                fb = False
                fs2 = fs
                f_sde = f_sde_h
                k_mtu = 0.0 if sk_h == 0.0 else k_m_h * ks / sk_h
                d_mtu = 0.0 if sd_h == 0.0 else d_m_h * d_t_h / sd_h
            take = (not done) and (conv or hit)
            if take:
                r_l = l
                r_v = v
                r_f = fs2 + f_sde
                r_k = k_mtu
                r_d = d_mtu
                r_fb = fb
            done = done or conv or hit
            # the next iterate, as be_step_c after an unconverged evaluation
            stp = max_step if step > max_step else (-max_step if step < -max_step else step)
            nl = l_it + stp
            if clamp:
                nl = min(max(nl, lo), hi)
            l_it = l_it if done else nl
        M[km + _M_A] = a
        M[km + _M_L_MTU] = l_mtu
        M[km + _M_U] = u
        M[km + _M_R] = r
        M[km + _M_DR] = dr
        M[km + _M_F] = r_f
        M[km + _M_K] = r_k
        M[km + _M_D] = r_d
        M[km + _M_FB] = 1.0 if r_fb else 0.0
        M[km + _M_FAIL] = 0.0
        M[km + _M_NEED] = 0.0 if done else 1.0
        M[km + _M_STRAIN] = (l_mtu - r_l - l_see0) / l_see0
        M[km + _M_V_PREV] = v_ce if done else M[km + _M_V_PREV]
        M[km + _M_V] = r_v
        M[km + _M_L_CE] = r_l
