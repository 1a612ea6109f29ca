"""Python entry points of the compiled kernels (validation, then one compiled call)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from server.control import ForceField
from server.intent import MModel, SimulationInputError, Trajectory, check_inputs
from server.intent.columns import trajectory_from_columns
from server.mtu import equations as eq
from server.protocol import FEATURE_PERIOD_MS

from ._m_kernel import cost_m, simulate_m, simulate_m_field


def steps_per_feature_row(model: MModel) -> int:
    """Steps of ``model.dt_s`` in one 40 ms feature row (40 at the live 1 ms; 10 for a
    model set up for a 4 ms training step). ValueError if dt does not divide the row."""
    n = FEATURE_PERIOD_MS * 1e-3 / model.dt_s
    if abs(n - round(n)) > 1e-9 or round(n) < 1:
        raise ValueError(
            f"dt_s = {model.dt_s:g} s does not divide the {FEATURE_PERIOD_MS:g} ms feature row"
        )
    return round(n)


def _steps(model: MModel, steps_per_row: int | None) -> int:
    return steps_per_feature_row(model) if steps_per_row is None else int(steps_per_row)


def simulate_batch(
    model: MModel,
    e_rows: ArrayLike,
    steps_per_row: int | None = None,
    tau_ext: ArrayLike | None = None,
    q0_rad: float = 0.0,
    field: ForceField | None = None,
    target_rad: float = 0.0,
    start_rad: float = 0.0,
) -> Trajectory:
    """Compiled twin of ``server.intent.simulate`` (same arguments and result).

    With ``field`` the external torque comes from the force field at the plant's
    position (target and start angles in rad) instead of ``tau_ext``.
    ``steps_per_row`` None: one 40 ms feature row per input row at the model's dt.
    """
    steps_per_row = _steps(model, steps_per_row)
    e, tau = check_inputs(e_rows, steps_per_row, tau_ext, model.config.activation.a_min)
    if not math.isfinite(q0_rad):
        raise SimulationInputError(f"q0_rad: not finite ({q0_rad})")
    args = (model.p, model.geom, model.act, model.joint.vector, model.lim, model.options())
    if field is None:
        out, ok = simulate_m(e, int(steps_per_row), tau, float(q0_rad), *args, model.delay_steps)
    else:
        out, ok = simulate_m_field(
            e, int(steps_per_row), float(target_rad), float(start_rad), field.as_array(),
            float(q0_rad), *args, model.delay_steps,
        )  # fmt: skip
    if not ok:
        raise SimulationInputError(f"q0_rad = {q0_rad}: no isometric equilibrium of the MTUs")
    return trajectory_from_columns(out)


def cost_batch(
    model: MModel,
    e_rows: NDArray[np.float64],
    q_target_rad: NDArray[np.float64],
    trial_start: NDArray[np.int64],
    steps_per_row: int | None = None,
    p: NDArray[np.float64] | None = None,
    newton_tol_m: float = eq.BE_TOL_M,
) -> NDArray[np.float64]:
    """The ``C_*`` cost vector of ``cost_m`` for the model (or parameters ``p``, (2, 19)).

    No validation beyond shapes: the trainer validates the dataset once and calls
    this thousands of times. ``steps_per_row`` None: 40 ms per row at the model's dt.
    ``newton_tol_m``: the MTUs' Newton tolerance [m]; the default is the framework's own
    (bit for bit ``simulate_batch``'s step); the training's objective passes
    ``BE_TOL_TRAIN_M``.
    """
    steps_per_row = _steps(model, steps_per_row)
    pp = model.p if p is None else p
    return cost_m(
        e_rows, q_target_rad, trial_start, int(steps_per_row), pp, model.geom, model.act,
        model.joint.vector, model.lim, model.options(), model.delay_steps, float(newton_tol_m),
    )  # fmt: skip
