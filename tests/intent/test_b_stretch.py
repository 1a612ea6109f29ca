"""B's compiled stretch (``BController.run_stretch``) against ``b_step`` taken one step
at a time with the stop rule written out in Python (``_stretch_ref``): equal returns,
state, signals and rows, bit for bit; an infinite angle is left to the per-step path."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from server.control import ForceField, PdGains
from server.intent import BController, BModel, build_m_model
from server.intent import stretch as sx
from server.intent._mlp import MlpWeights
from tests.intent._stretch_ref import COLS, N_COLS, compare_stretches

FIELD = ForceField(magnitude_nm=4.0, half_width_rad=math.radians(8.0), ramp_rad=math.radians(2.0))


def _controller() -> BController:
    """A linear MLP q_r = 2 (x1 - x0) (illustrative weights) on the Puma 560 joint."""
    w = np.array([[-2.0], [2.0]])
    mlp = MlpWeights(
        weights=(w,), biases=(np.zeros(1),), activation="identity",
        x_mean=np.zeros(2), x_scale=np.ones(2), y_mean=0.0, y_scale=1.0, n_lags=1,
    )  # fmt: skip
    return BController(BModel(mlp=mlp, gains=PdGains(), joint=build_m_model().joint))


def _feed(ctrl: BController, i: int) -> None:
    d = 0.2 * math.sin(2 * math.pi * 0.4 * i * 1e-3)
    ctrl.on_features(np.array([0.5 - d, 0.5 + d]))


def test_b_stretch_equals_b_step() -> None:
    statuses = compare_stretches(
        _controller, _feed, FIELD.as_array(), sx.N_SIG_NO_ACTIVATIONS, steps=8000, seed=1
    )
    assert statuses[sx.DONE] > 20 and statuses[sx.STOP] > 20, statuses


def test_an_infinite_angle_is_left_to_the_per_step_path() -> None:
    ctrl = _controller()
    ctrl.state = replace(ctrl.state, q_f_rad=math.inf)
    before = ctrl.state
    rows = np.full((5, N_COLS), -5.0)
    watch = np.zeros(sx.N_WATCH)
    t_rows = np.full(5, -5.0)
    k, status, sig = ctrl.run_stretch(
        5, 0.0, watch, np.zeros(1), rows, np.zeros(N_COLS), COLS, np.arange(5) * 1e-3, t_rows
    )
    assert (k, status, sig) == (0, sx.BAIL, None)
    assert ctrl.state is before and np.all(rows == -5.0) and np.all(t_rows == -5.0)
    try:  # what the per-step path does with it: a controller fault in the loop
        ctrl.step(0.0)
    except ValueError:
        pass
    else:
        raise AssertionError("b_step accepted an infinite angle")
