"""B's step builds its new state field by field: the same state and signals as the
``dataclasses.replace`` it replaced (the reference below: b_step before commit 1b40ddc's
successor, in behaviour), compared exactly over a seeded torque sequence."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from server.control import PdGains, pd_torque_nm
from server.dynamics import JointCoefficients, gravity_torque_nm, plant_step_scalar
from server.intent._b import BModel, BState, b_step
from server.intent._signals import StepSignals


def reference_b_step(state: BState, tau_ext_nm: float, model: BModel) -> tuple[BState, StepSignals]:
    cv = model.joint.vector
    g_r = gravity_torque_nm(state.q_r_rad, cv)
    k, d = model.gains.k_b_nm_rad, model.d_b_nm_s_rad
    tau_f = pd_torque_nm(
        state.q_r_rad, state.dq_r_rad_s, state.q_f_rad, state.dq_f_rad_s, k, d, g_r
    )
    q_f, dq_f, _ = plant_step_scalar(
        state.q_f_rad, state.dq_f_rad_s, tau_f, tau_ext_nm, model.dt_s, cv
    )
    new = replace(state, q_f_rad=float(q_f), dq_f_rad_s=float(dq_f))
    return new, StepSignals(
        q_r_rad=state.q_r_rad,
        dq_r_rad_s=state.dq_r_rad_s,
        q_f_rad=new.q_f_rad,
        dq_f_rad_s=new.dq_f_rad_s,
        tau_r_nm=0.0,
        tau_f_nm=float(tau_f),
        tau_ext_nm=float(tau_ext_nm),
        k_nm_rad=k,
        d_nm_s_rad=d,
    )


def test_b_step_equals_the_replace_reference() -> None:
    # The MLP is not used by the step; illustrative joint values (not a fitted model).
    model = BModel(mlp=None, gains=PdGains(), joint=JointCoefficients(0.05, 1.2, 0.3))  # type: ignore[arg-type]
    rng = np.random.default_rng(7)
    history = ((0.1, 0.2), (0.3, 0.4))
    a = b = BState(0.3, 0.5, 0.0, 0.0, 0.01, history)
    for i in range(3000):
        if i % 40 == 0:  # a new intent each feature window, as b_on_features sets it
            q_r, dq_r = float(rng.uniform(-1.0, 1.0)), float(rng.normal(0.0, 2.0))
            a = replace(a, q_r_rad=q_r, dq_r_rad_s=dq_r)
            b = replace(b, q_r_rad=q_r, dq_r_rad_s=dq_r)
        tau = float(rng.normal(0.0, 1.0))
        a, sa = b_step(a, tau, model)
        b, sb = reference_b_step(b, tau, model)
        assert a == b and sa == sb, f"step {i}"
        assert a.history is history
    assert a.q_f_rad != 0.0
