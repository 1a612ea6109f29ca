"""Plant M ddq + g(q) = tau_f + tau_ext + tau_limit with semi-implicit Euler."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from server.dynamics import (
    DynamicsInputError,
    JointCoefficients,
    PlantState,
    plant_step,
    plant_step_scalar,
    puma560,
)

DT_S = 1e-3
COEFFS = {
    True: puma560(armature=True).coefficients(),
    False: puma560(armature=False).coefficients(),
}
ROBOT = puma560()


def _potential_j(c: JointCoefficients, q: float) -> float:
    # P(q) with dP/dq = g(q) = g_cos cos q + g_sin sin q.
    return c.g_cos_nm * math.sin(q) - c.g_sin_nm * math.cos(q)


@pytest.mark.parametrize("armature", [True, False])
@pytest.mark.parametrize("q0", [-1.2, 0.0, 0.5, 1.3])
def test_gravity_compensated_joint_stays_put(armature, q0) -> None:
    c = COEFFS[armature]
    state = PlantState(q0, 0.0)
    for _ in range(2000):
        state = plant_step(state, c.gravity_nm(state.q_rad), 0.0, DT_S, c)
    # Only rounding acts: ddq = (g - g)/M = 0 exactly, so the state is unchanged.
    assert state.q_rad == q0 and state.dq_rad_s == 0.0


def test_step_matches_pinocchio_forward_dynamics() -> None:
    c = COEFFS[True]
    rng = np.random.default_rng(3)
    for q, dq, tau in rng.uniform([-1.3, -4, -40], [1.3, 4, 40], size=(200, 3)):
        q_next, dq_next, ddq = plant_step_scalar(q, dq, tau, 0.0, DT_S, c.as_array())
        ddq_pin = ROBOT.forward_dynamics(q, dq, tau)  # inside the limits: no limit torque
        assert ddq == pytest.approx(ddq_pin, rel=1e-10, abs=1e-10)
        # Semi-implicit Euler: velocity first, position with the new velocity.
        assert dq_next == pytest.approx(dq + DT_S * ddq_pin, rel=1e-12, abs=1e-12)
        assert q_next == pytest.approx(q + DT_S * dq_next, rel=1e-12, abs=1e-12)


def test_tau_f_and_tau_ext_enter_the_same_way() -> None:
    v = COEFFS[True].as_array()
    a = plant_step_scalar(0.2, 0.1, 5.0, 2.0, DT_S, v)
    b = plant_step_scalar(0.2, 0.1, 2.0, 5.0, DT_S, v)
    assert a == pytest.approx(b, rel=1e-15)
    c = plant_step_scalar(0.2, 0.1, 7.0, 0.0, DT_S, v)
    assert a == pytest.approx(c, rel=1e-15)


def test_readable_step_equals_scalar_step() -> None:
    c = COEFFS[False]
    s = plant_step(PlantState(1.45, 0.3), 1.0, -2.0, DT_S, c)  # beyond the upper limit
    q, dq, _ = plant_step_scalar(1.45, 0.3, 1.0, -2.0, DT_S, c.as_array())
    assert (s.q_rad, s.dq_rad_s) == (q, dq)


def _settle_steps(c: JointCoefficients, k: float, d: float, decay: float) -> int:
    """Steps in which the slowest mode of the PD loop decays by e^-decay, and at least
    15 s (near critical damping the decay carries a factor 1 + rate t).

    Gravity is compensated only at q_r, so about q_r the loop's stiffness is K + g'(q)
    and g' reaches -max|g'| = -hypot(g_cos, g_sin): the slowest decay rate [1/s] is that
    of the linear loop (M, D, K - max|g'|), (D - sqrt(D² - 4 K M)) / 2M when overdamped,
    D / 2M otherwise. Bounding it with K alone (omega, zeta) overstates it up to fourfold:
    at omega = 5 rad/s, zeta = 2, without armature it is 0.31 1/s, not 1.25 1/s.
    """
    m = c.inertia_kg_m2
    k_lo = k - math.hypot(c.g_cos_nm, c.g_sin_nm)
    disc = d * d - 4.0 * k_lo * m
    rate_1_s = (d - math.sqrt(disc)) / (2.0 * m) if disc > 0.0 else d / (2.0 * m)
    return math.ceil(max(15.0, decay / rate_1_s) / DT_S)


def _pd_settle(c: JointCoefficients, k: float, d: float, q_r: float, q0: float, dq0: float, n: int):
    """PD law about a fixed q_r with gravity compensation at q_r (the laws of §3.6/3.7
    reduce to this for a constant intent). Returns final state and the Lyapunov
    function V_n (kinetic + spring + gravity potential + the g(q_r) work)."""
    v = c.as_array()
    g_r = c.gravity_nm(q_r)
    m = c.inertia_kg_m2
    p_r = _potential_j(c, q_r)

    def lyapunov(q: float, dq: float) -> float:
        return (
            0.5 * m * dq**2 + 0.5 * k * (q - q_r) ** 2 + _potential_j(c, q) - p_r - g_r * (q - q_r)
        )

    q, dq = q0, dq0
    energy = np.empty(n + 1)
    energy[0] = lyapunov(q, dq)
    for i in range(n):
        tau = k * (q_r - q) - d * dq + g_r
        q, dq, _ = plant_step_scalar(q, dq, tau, 0.0, DT_S, v)
        energy[i + 1] = lyapunov(q, dq)
    return q, dq, energy


# Parametrised by natural frequency and damping ratio; each example is simulated until
# its slowest mode has decayed by e^-14, at least 15 s (`_settle_steps`: 15 s to 45 s).
# K >= M omega² >= 0.62 * 25 = 15.5 N·m/rad > max|g'| = m g0 |r| = 11.65 N·m/rad, so the
# equilibrium is unique (omega >= 5 rad/s).
@given(
    armature=st.booleans(),
    omega=st.floats(5.0, 40.0),
    zeta=st.floats(0.2, 2.0),
    q_r=st.floats(-1.2, 1.2),
    q0=st.floats(-1.3, 1.3),
    dq0=st.floats(-3.0, 3.0),
)
@settings(max_examples=50, deadline=None)
def test_pd_closed_loop_settles_with_non_increasing_energy(armature, omega, zeta, q_r, q0, dq0):
    c = COEFFS[armature]
    m = c.inertia_kg_m2
    k, d = m * omega**2, 2.0 * zeta * omega * m
    q, dq, energy = _pd_settle(c, k, d, q_r, q0, dq0, _settle_steps(c, k, d, 14.0))
    # q = q_r is the equilibrium (g is compensated at q_r) and the only one since
    # K > max|g'|; e^-14 decay of a state of order 3 leaves < 1e-5.
    assert abs(q - q_r) < 1e-4 and abs(dq) < 1e-3
    # dV/dt = -D dq² <= 0 in continuous time (the soft limits only remove energy while
    # q0 starts inside them; V omits their spring, which is <= V with it). Symplectic
    # Euler adds an O(dt omega) relative oscillation of V (it conserves a modified energy).
    tol = 2.0 * DT_S * omega * energy[0] + 1e-12
    assert np.all(energy <= energy[0] + tol)
    assert energy[-1] < 1e-3 * energy[0] + 1e-9


@given(armature=st.booleans(), omega=st.floats(5.0, 40.0), q0=st.floats(-1.0, 1.0))
@settings(max_examples=30, deadline=None)
def test_undamped_closed_loop_keeps_energy_bounded(armature, omega, q0) -> None:
    # D = 0 (allowed, D >= 0): no dissipation anywhere in the plant, so the joint
    # cannot settle; it must not gain energy either (symplectic: no drift).
    c = COEFFS[armature]
    k = c.inertia_kg_m2 * omega**2
    _, _, energy = _pd_settle(c, k, 0.0, 0.0, q0, 0.0, 10000)
    tol = 2.0 * DT_S * omega * energy[0] + 1e-12
    assert np.all(np.abs(energy - energy[0]) <= tol)


@pytest.mark.parametrize(
    ("args", "field"),
    [
        ((math.nan, 0.0, 1e-3), "tau_f_nm"),
        ((0.0, math.inf, 1e-3), "tau_ext_nm"),
        ((0.0, 0.0, 0.0), "dt_s"),
        ((0.0, 0.0, math.nan), "dt_s"),
    ],
)
def test_bad_step_input_is_rejected(args, field) -> None:
    with pytest.raises(DynamicsInputError, match=field):
        plant_step(PlantState(0.0, 0.0), *args, COEFFS[True])


@pytest.mark.parametrize(
    ("q", "dq", "field"), [(math.nan, 0.0, "q_rad"), (0.0, math.inf, "dq_rad_s")]
)
def test_bad_state_is_rejected(q, dq, field) -> None:
    with pytest.raises(DynamicsInputError, match=field):
        PlantState(q, dq)
