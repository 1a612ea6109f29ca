"""The training's Newton tolerance (``cost_batch(..., newton_tol_m)``, server.mtu
``BE_TOL_TRAIN_M``): the default is the framework's own step bit for bit, and the
looser training tolerance moves the cost only far below the 8 ms step's own error."""

from __future__ import annotations

import numpy as np

from server.intent import MConfig, build_m_model
from server.kernels import _layout as lay
from server.kernels import cost_batch, simulate_batch
from server.mtu import equations as eq
from server.training import training_config

from .test_kernel import _input


def _case():
    model = build_m_model(training_config(MConfig(), 8.0))
    e = _input(6.0)
    q_target = np.linspace(0.0, 0.3, e.shape[0])
    return model, e, q_target, np.array([0, e.shape[0]])


def test_default_tolerance_is_the_framework_step() -> None:
    model, e, q, ts = _case()
    res = cost_batch(model, e, q, ts)
    assert np.array_equal(res, cost_batch(model, e, q, ts, newton_tol_m=eq.BE_TOL_M))
    traj = simulate_batch(model, e, q0_rad=float(q[0]))
    q_f = traj.q_f_rad[4::5]  # 5 steps of 8 ms per 40 ms row: the row's last step
    sse = 0.0
    for d in q_f - q:  # the kernel's order of summation
        sse += d * d
    assert res[lay.C_SSE_QF] == sse  # the same step, bit for bit


def test_training_tolerance_changes_the_cost_by_less_than_1e_6() -> None:
    model, e, q, ts = _case()
    exact = cost_batch(model, e, q, ts)
    loose = cost_batch(model, e, q, ts, newton_tol_m=eq.BE_TOL_TRAIN_M)
    assert loose[lay.C_N] == exact[lay.C_N]
    rel = abs(loose[lay.C_SSE_QF] / exact[lay.C_SSE_QF] - 1.0)
    # l_CE moves by ~1e-11 m mean, 6e-8 m at most per step (server.mtu._implicit); the
    # sum of squares of this smooth input by ~1e-8 relative (a poor model near the joint
    # limits amplifies such differences to ~1e-5). > 0: the tolerance reaches the kernel.
    assert 0.0 < rel < 1e-6
