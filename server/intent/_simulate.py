"""Run method M over an input, readable path: ``simulate(...) -> Trajectory``."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from server.mtu import equations as eq

from . import columns as lay
from ._inputs import SimulationInputError, check_inputs
from ._m_model import EXT, FLEX, MModel
from ._m_step import MSignals, MState, m_initial_state, m_step, newton_failed, with_input
from ._trajectory import Trajectory
from .columns import trajectory_from_columns


def signals_row(sig: MSignals, state: MState, model: MModel, out: NDArray[np.float64]) -> None:
    """Write one readable step into the kernel's row layout (``columns``)."""
    st = sig.step
    out[lay.O_T] = state.t_s
    for i in (EXT, FLEX):
        s = sig.be[i]
        l_see0 = float(model.p[i, 13])
        out[lay.O_E + i] = state.e_norm[i]
        out[lay.O_A + i] = sig.activation[i]
        out[lay.O_L_CE + i] = s[eq.B_L_CE]
        out[lay.O_L_MTU + i] = sig.l_mtu_m[i]
        out[lay.O_F_CE + i] = s[eq.B_F_CE]
        out[lay.O_F_PEE + i] = s[eq.B_F_PEE]
        out[lay.O_F_SEE + i] = s[eq.B_F_SEE]
        out[lay.O_F_SDE + i] = s[eq.B_F_SDE]
        out[lay.O_F_MTU + i] = s[eq.B_F_SEE] + s[eq.B_F_SDE]
        out[lay.O_K_M + i] = s[eq.B_K_M]
        out[lay.O_K_T + i] = s[eq.B_K_T]
        out[lay.O_D_M + i] = s[eq.B_D_M]
        out[lay.O_D_T + i] = s[eq.B_D_T]
        out[lay.O_R + i] = sig.moment_arm_m[i]
        out[lay.O_TENDON_STRAIN + i] = (sig.l_mtu_m[i] - s[eq.B_L_CE] - l_see0) / l_see0
    out[lay.O_Q_R] = st.q_r_rad
    out[lay.O_DQ_R] = st.dq_r_rad_s
    out[lay.O_DDQ_R] = sig.ddq_r_rad_s2
    out[lay.O_Q_F] = st.q_f_rad
    out[lay.O_DQ_F] = st.dq_f_rad_s
    out[lay.O_TAU_R] = st.tau_r_nm
    out[lay.O_K] = st.k_nm_rad
    out[lay.O_K_FORCE] = sig.k_force_nm_rad
    out[lay.O_K_MTU] = sig.k_mtu_nm_rad
    out[lay.O_D] = st.d_nm_s_rad
    out[lay.O_TAU_F] = st.tau_f_nm
    out[lay.O_TAU_EXT] = st.tau_ext_nm
    out[lay.O_K_VIOL] = float(sig.k_violated)
    out[lay.O_D_VIOL] = float(sig.d_violated)
    out[lay.O_FALLBACK] = float(sum(int(s[eq.B_N_FALLBACK]) for s in sig.be))
    out[lay.O_NEWTON_FAIL] = float(newton_failed(sig))


def simulate(
    model: MModel,
    e_rows: ArrayLike,
    steps_per_row: int = 40,
    tau_ext: ArrayLike | None = None,
    q0_rad: float = 0.0,
) -> Trajectory:
    """Method M over an input, one readable ``m_step`` per fixed step.

    e_rows: (k, 2) normalised EMG (extensor = channel 4, flexor = channel 8), each
    row held for ``steps_per_row`` steps of ``model.dt_s`` (40 x 1 ms = the 40 ms
    feature step); tau_ext: (k * steps_per_row,) external torque [N·m] or None.
    Starts at rest at q0 under the first row's input. ``server.kernels.simulate_batch``
    computes the same thing compiled.
    """
    e, tau = check_inputs(e_rows, steps_per_row, tau_ext, model.config.activation.a_min)
    if not math.isfinite(q0_rad):
        raise SimulationInputError(f"q0_rad: not finite ({q0_rad})")
    out = np.empty((lay.N_OUT, e.shape[0] * steps_per_row))
    state = m_initial_state(model, q0_rad, (float(e[0, 0]), float(e[0, 1])))
    j = 0
    for row in e:
        state = with_input(state, (float(row[0]), float(row[1])))
        for _ in range(steps_per_row):
            state, sig = m_step(state, float(tau[j]), model)
            signals_row(sig, state, model, out[:, j])
            j += 1
    return trajectory_from_columns(out)
