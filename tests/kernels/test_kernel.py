"""The compiled kernel against the readable framework."""

from __future__ import annotations

import math

import numpy as np
import pytest

from server.control import ForceField
from server.intent import build_m_model, simulate
from server.kernels import MController, cost_batch, simulate_batch
from server.kernels import _layout as lay


@pytest.fixture(scope="module")
def model():
    return build_m_model()


def _input(seconds: float) -> np.ndarray:
    """Co-contraction sweeping 0.2-0.6 with a small flexor-extensor difference: the
    joint moves about +-20 deg with K > 0 throughout. (Large differences drive the
    untrained default MTUs into the joint limits, where K collapses and the two
    paths' ~1e-15 differences are amplified by the unstable plant; that compares
    chaos, not code.)"""
    t = np.arange(0.0, seconds, 0.04)
    c = 0.4 + 0.2 * np.sin(2 * np.pi * 0.05 * t)
    d = 0.015 * np.sin(2 * np.pi * 0.2 * t)
    return np.column_stack([c - d, c + d])


@pytest.mark.slow
def test_kernel_equals_readable_over_60_s(model):
    # Issue 2 §4: equal within 1e-9 relative over a 60 s input. The paths differ
    # in where M and g come from (Pinocchio calls vs the coefficients fitted to
    # them, ~1e-15 apart) and in operation order; relative to each signal's range.
    e = _input(60.0)
    tau = 0.5 * np.sin(np.arange(e.shape[0] * 40) * 1e-3)
    a = simulate(model, e, 40, tau_ext=tau)
    b = simulate_batch(model, e, 40, tau_ext=tau)
    ca, cb = a.columns(), b.columns()
    assert ca.keys() == cb.keys()
    for name in ca:
        scale = np.max(np.abs(ca[name]))
        if scale == 0.0:
            np.testing.assert_array_equal(cb[name], 0.0)
            continue
        assert np.max(np.abs(ca[name] - cb[name])) / scale < 1e-9, name
    assert a.counters() == b.counters()


def test_force_field_variant_matches_explicit_torque(model):
    # simulate_m_field evaluates the field at the plant state before each step;
    # replaying the torques it reports through the plain kernel reproduces it.
    field = ForceField(magnitude_nm=5.0, half_width_rad=math.radians(10.0))
    e = np.tile([[0.05, 0.5]], (60, 1))
    with_field = simulate_batch(model, e, 40, field=field, target_rad=0.02, start_rad=0.0)
    assert np.any(with_field.tau_ext_nm != 0.0)
    replay = simulate_batch(model, e, 40, tau_ext=with_field.tau_ext_nm)
    np.testing.assert_allclose(replay.q_f_rad, with_field.q_f_rad, rtol=0, atol=1e-15)


def test_cost_matches_full_simulation(model):
    e = _input(4.0)
    q_target = np.linspace(0.0, 0.01, e.shape[0])
    res = cost_batch(model, e, q_target, np.array([0, e.shape[0]]), 40)
    traj = simulate_batch(model, e, 40, q0_rad=float(q_target[0]))
    q_f_at_rows = traj.q_f_rad[39::40]
    q_r_at_rows = traj.q_r_rad[39::40]
    assert res[lay.C_N] == e.shape[0]
    assert res[lay.C_SSE_QF] == pytest.approx(np.sum((q_f_at_rows - q_target) ** 2), rel=1e-12)
    assert res[lay.C_SSE_QR] == pytest.approx(np.sum((q_r_at_rows - q_target) ** 2), rel=1e-12)
    assert res[lay.C_MAX_ABS_TAU_F] == pytest.approx(np.max(np.abs(traj.tau_f_nm)), rel=1e-12)


def test_cost_trials_start_from_rest_independently(model):
    e = _input(2.0)
    q = np.zeros(e.shape[0])
    one = cost_batch(model, e, q, np.array([0, e.shape[0]]), 40)
    two = cost_batch(
        model,
        np.vstack([e, e]),
        np.concatenate([q, q]),
        np.array([0, e.shape[0], 2 * e.shape[0]]),
        40,
    )
    assert two[lay.C_SSE_QF] == pytest.approx(2 * one[lay.C_SSE_QF], rel=1e-12)


def test_live_controller_equals_batch(model):
    ctrl = MController(model, extensor=3, flexor=7)
    e = _input(2.0)
    batch = simulate_batch(model, np.vstack([[model.config.activation.a_min] * 2, e]), 40)
    ctrl.reset(0.0)
    q = []
    for _ in range(40):
        q.append(ctrl.step(0.0).q_f_rad)
    for row in e:
        feat = np.full(8, 0.5)
        feat[3], feat[7] = row
        ctrl.on_features(feat)
        for _ in range(40):
            q.append(ctrl.step(0.0).q_f_rad)
    np.testing.assert_allclose(q, batch.q_f_rad, rtol=0, atol=1e-14)
