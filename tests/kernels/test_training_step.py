"""The compiled kernel at a coarser training step (server.training.training_config):
the step follows the model's dt everywhere, and the cost is the simulation's."""

from __future__ import annotations

import numpy as np
import pytest

from server.intent import MConfig, build_m_model
from server.kernels import MController, cost_batch, simulate_batch, steps_per_feature_row
from server.kernels import _layout as lay
from server.training import training_config

from .test_kernel import _input


@pytest.fixture(scope="module")
def coarse():
    return build_m_model(training_config(MConfig(), 4.0))


def test_steps_per_row_follow_the_model_dt(coarse) -> None:
    assert steps_per_feature_row(build_m_model()) == 40
    assert steps_per_feature_row(coarse) == 10
    assert coarse.options()[lay.OPT_DT] == 0.004
    bad = build_m_model(MConfig(dt_s=0.003, activation={"kind": "first_order"}))
    with pytest.raises(ValueError, match="does not divide the 40 ms feature row"):
        steps_per_feature_row(bad)


def test_coarse_cost_is_the_coarse_simulation(coarse) -> None:
    e = _input(4.0)
    q_target = np.linspace(0.0, 0.01, e.shape[0])
    res = cost_batch(coarse, e, q_target, np.array([0, e.shape[0]]))  # steps from dt
    assert np.array_equal(res, cost_batch(coarse, e, q_target, np.array([0, e.shape[0]]), 10))
    traj = simulate_batch(coarse, e, q0_rad=float(q_target[0]))
    assert len(traj) == e.shape[0] * 10
    np.testing.assert_array_equal(np.diff(traj.t_s)[:3], 0.004)
    q_f = traj.q_f_rad[9::10]
    assert res[lay.C_N] == e.shape[0]
    assert res[lay.C_SSE_QF] == pytest.approx(np.sum((q_f - q_target) ** 2), rel=1e-12)
    # and it is not the 1 ms cost (the step does change the arithmetic)
    fine = cost_batch(build_m_model(), e, q_target, np.array([0, e.shape[0]]))
    assert fine[lay.C_SSE_QF] != res[lay.C_SSE_QF]


def test_live_controller_rest_under_the_first_row_equals_batch() -> None:
    # cost_m and simulate_batch start each trial at rest under its first row's
    # inputs; reset(e_rest=...) gives the live controller the same start.
    model = build_m_model()
    e = _input(2.0)
    ctrl = MController(model, extensor=3, flexor=7)
    ctrl.reset(0.0, e_rest=(float(e[0, 0]), float(e[0, 1])))
    q = []
    for row in e:
        feat = np.full(8, 0.5)
        feat[3], feat[7] = row
        ctrl.on_features(feat)
        q.extend(ctrl.step(0.0).q_f_rad for _ in range(40))
    np.testing.assert_array_equal(q, simulate_batch(model, e).q_f_rad)
