"""Method M, one fixed step, readable: a pure function of a frozen state.

    e (normalised EMG, held) -> activation dynamics -> 2 MTUs on the link (l_MTU,
    r from s_r) -> tau_r, K, D -> intent model M ddq_r = tau_r -> s_r
    -> impedance law tau_f -> plant M ddq_f + g(q_f) = tau_f + tau_ext -> s_f

Time levels of one step n -> n+1 (dt = 1 ms), the same in the compiled kernel:
1. a_{n+1} from the held input;
2. l_MTU, r, dr/dq and dl_MTU/dt = r dq_r from s_r^n (the MTUs see only the
   intent, never the plant: a perturbation moves q_f, not the intent, §3.6);
3. l_CE^{n+1} by one backward-Euler step (``be_step_c``) at those inputs;
4. F_i = F_SEE + F_SDE -> tau_r, K, D (K >= k_min, D >= 0 enforced and counted);
5. intent: ddq_r = (tau_r + tau_limit [- g(q_r) with intent_gravity]) / M,
   semi-implicit Euler -> s_r^{n+1};
6. tau_f = M ddq_r + K (q_r - q_f) + D (dq_r - dq_f) + g(q_r), at s_r^{n+1}, s_f^n;
7. plant: semi-implicit Euler under tau_f + tau_ext -> s_f^{n+1}.
The readable path takes M and g from Pinocchio (``RobotJoint``); the kernel from
the coefficients Pinocchio gives (``JointCoefficients``): equal to ~1e-12.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from server.dynamics import soft_limit_torque_nm
from server.mtu import (
    STATUS_NOT_CONVERGED,
    activation_step,
    joint_impedance2,
    mtu_kinematics,
    steady_state,
)
from server.mtu import equations as eq

from ._m_model import EXT, FLEX, MModel
from ._signals import StepSignals


@dataclass(frozen=True, slots=True)
class MtuPairState:
    """Per-MTU state, each a (extensor, flexor) pair. l_ce [m], v [m/s], the
    velocity one step earlier (Newton's start point), activation filter u1, u2
    [-], and the delay line of the input (newest first)."""

    l_ce_m: tuple[float, float]
    v_m_s: tuple[float, float]
    v_prev_m_s: tuple[float, float]
    u1: tuple[float, float]
    u2: tuple[float, float]
    delay: tuple[tuple[float, ...], tuple[float, ...]] = ((), ())


@dataclass(frozen=True, slots=True)
class MState:
    """The whole framework's state between steps."""

    t_s: float
    e_norm: tuple[float, float]  # held normalised EMG (extensor, flexor)
    mtu: MtuPairState
    q_r_rad: float
    dq_r_rad_s: float
    q_f_rad: float
    dq_f_rad_s: float


@dataclass(frozen=True, slots=True)
class MSignals:
    """Everything one step computes (panels A-I): see ``Trajectory`` for names."""

    step: StepSignals
    activation: tuple[float, float]
    l_mtu_m: tuple[float, float]
    moment_arm_m: tuple[float, float]
    be: tuple[tuple, tuple]  # the two be_step tuples (layout B_* of _equations)
    ddq_r_rad_s2: float
    k_force_nm_rad: float
    k_mtu_nm_rad: float
    k_violated: bool
    d_violated: bool


def m_initial_state(
    model: MModel, q0_rad: float = 0.0, e0: tuple[float, float] | None = None
) -> MState:
    """At rest at q0 under a constant input e0 (default: the activation floor):
    activation filters at steady state, each CE at its isometric equilibrium."""
    a_min = model.config.activation.a_min
    e0 = e0 or (a_min, a_min)
    l_ce, u1, u2, delay = [], [], [], []
    for i in (EXT, FLEX):
        zi = steady_state(e0[i], model.config.activation)
        a0, _, _ = activation_step(e0[i], float(zi[0]), float(zi[1]), model.act)
        l_mtu, _, _ = mtu_kinematics(q0_rad, *model.geom[i, :2], model.geom[i, 2])
        l0, ok = eq.equilibrium_l_ce(l_mtu, a0, model.p[i])
        if not ok:
            raise ValueError(
                f"{'extensor' if i == EXT else 'flexor'}: no isometric equilibrium at "
                f"q0 = {q0_rad} rad (l_MTU = {l_mtu:.4f} m, l_see0 = {model.p[i][13]:.4f} m)"
            )
        l_ce.append(float(l0))
        u1.append(float(zi[0]))
        u2.append(float(zi[1]))
        delay.append(tuple(float(x) for x in zi[2:]))
    mtu = MtuPairState(
        l_ce_m=(l_ce[0], l_ce[1]),
        v_m_s=(0.0, 0.0),
        v_prev_m_s=(0.0, 0.0),
        u1=(u1[0], u1[1]),
        u2=(u2[0], u2[1]),
        delay=(delay[0], delay[1]),
    )
    return MState(0.0, (float(e0[0]), float(e0[1])), mtu, q0_rad, 0.0, q0_rad, 0.0)


def m_step(state: MState, tau_ext_nm: float, model: MModel) -> tuple[MState, MSignals]:
    """Advance the framework by one step of ``model.dt_s`` (see module docstring)."""
    cfg = model.config
    dt = cfg.dt_s
    q_r, dq_r = state.q_r_rad, state.dq_r_rad_s
    ms = state.mtu

    a, u1, u2, delay, l_mtu, r, dr, be = [], [], [], [], [], [], [], []
    for i in (EXT, FLEX):
        # 1. activation (through the electromechanical delay line, if any)
        line = (state.e_norm[i], *ms.delay[i])
        e_delayed = line[-1] if model.delay_steps else state.e_norm[i]
        delay.append(line[:-1] if model.delay_steps else ())
        ai, u1i, u2i = activation_step(e_delayed, ms.u1[i], ms.u2[i], model.act)
        # 2. geometry from the intent's state
        li, ri, dri = mtu_kinematics(q_r, model.geom[i, 0], model.geom[i, 1], model.geom[i, 2])
        # 3. contraction dynamics
        s = eq.be_step(
            ms.l_ce_m[i], ms.v_m_s[i], ms.v_prev_m_s[i],
            li, ri * dq_r, ai, dt, model.p[i], cfg.clamp_l_ce,
        )  # fmt: skip
        a.append(float(ai))
        u1.append(float(u1i))
        u2.append(float(u2i))
        l_mtu.append(li)
        r.append(ri)
        dr.append(dri)
        be.append(s)

    # 4. joint space: F_i = F_SEE + F_SDE, stiffness K_i and damping D_i of the MTU
    f = [be[i][eq.B_F_SEE] + be[i][eq.B_F_SDE] for i in (EXT, FLEX)]
    k_i = [be[i][eq.B_K_MTU] for i in (EXT, FLEX)]
    d_i = [be[i][eq.B_D_MTU] for i in (EXT, FLEX)]
    tau_r, k, d, _, _, kv, dv = joint_impedance2(
        f[EXT], r[EXT], dr[EXT], k_i[EXT], d_i[EXT],
        f[FLEX], r[FLEX], dr[FLEX], k_i[FLEX], d_i[FLEX],
        cfg.k_min_nm_rad,
    )  # fmt: skip
    k_force = f[EXT] * dr[EXT] + f[FLEX] * dr[FLEX]
    k_mtu = k_i[EXT] * r[EXT] ** 2 + k_i[FLEX] * r[FLEX] ** 2

    # 5. intent model (Pinocchio forward dynamics; gravity compensated by default)
    robot, lim = model.robot, model.lim
    g_r = robot.gravity_nm(q_r)
    tau_in = tau_r + soft_limit_torque_nm(q_r, dq_r, lim) + (0.0 if cfg.intent_gravity else g_r)
    ddq_r = robot.forward_dynamics(q_r, dq_r, tau_in)
    dq_r1 = dq_r + dt * ddq_r
    q_r1 = q_r + dt * dq_r1

    # 6. variable impedance law at the new intent and the current plant state
    m_r1 = robot.inertia_kg_m2(q_r1)
    tau_f = (
        m_r1 * ddq_r
        + k * (q_r1 - state.q_f_rad)
        + d * (dq_r1 - state.dq_f_rad_s)
        + robot.gravity_nm(q_r1)
    )

    # 7. plant
    q_f, dq_f = state.q_f_rad, state.dq_f_rad_s
    tau_lim_f = soft_limit_torque_nm(q_f, dq_f, lim)
    ddq_f = robot.forward_dynamics(q_f, dq_f, tau_f + tau_ext_nm + tau_lim_f)
    dq_f1 = dq_f + dt * ddq_f
    q_f1 = q_f + dt * dq_f1

    mtu = MtuPairState(
        l_ce_m=(float(be[EXT][eq.B_L_CE]), float(be[FLEX][eq.B_L_CE])),
        v_m_s=(float(be[EXT][eq.B_V]), float(be[FLEX][eq.B_V])),
        v_prev_m_s=ms.v_m_s,
        u1=(u1[0], u1[1]),
        u2=(u2[0], u2[1]),
        delay=(delay[0], delay[1]),
    )
    new = replace(
        state, t_s=state.t_s + dt, mtu=mtu,
        q_r_rad=q_r1, dq_r_rad_s=dq_r1, q_f_rad=q_f1, dq_f_rad_s=dq_f1,
    )  # fmt: skip
    step = StepSignals(
        q_r_rad=q_r1,
        dq_r_rad_s=dq_r1,
        q_f_rad=q_f1,
        dq_f_rad_s=dq_f1,
        tau_r_nm=float(tau_r),
        tau_f_nm=float(tau_f),
        tau_ext_nm=float(tau_ext_nm),
        k_nm_rad=float(k),
        d_nm_s_rad=float(d),
        activations=(a[0], a[1]),
    )
    return new, MSignals(
        step=step,
        activation=(a[0], a[1]),
        l_mtu_m=(l_mtu[0], l_mtu[1]),
        moment_arm_m=(r[0], r[1]),
        be=(be[0], be[1]),
        ddq_r_rad_s2=float(ddq_r),
        k_force_nm_rad=float(k_force),
        k_mtu_nm_rad=float(k_mtu),
        k_violated=bool(kv),
        d_violated=bool(dv),
    )


def with_input(state: MState, e_norm: tuple[float, float]) -> MState:
    """A new feature window: hold the normalised inputs (extensor, flexor)."""
    e = (float(e_norm[EXT]), float(e_norm[FLEX]))
    if not all(np.isfinite(e)):
        raise ValueError(f"e_norm: non-finite input {e}")
    return replace(state, e_norm=e)


def newton_failed(sig: MSignals) -> int:
    """How many of the two MTU steps stopped before Newton converged."""
    return sum(int(s[eq.B_STATUS]) & STATUS_NOT_CONVERGED != 0 for s in sig.be)
