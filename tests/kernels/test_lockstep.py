"""The lock-step training cost against the sequential kernel (``cost_batch``).

Small inputs (a few trials of a few hundred steps) keep the tests fast; the kernel
itself is compiled once and cached (cache=True).
"""

from __future__ import annotations

import numpy as np
import pytest

from server.intent import build_m_model
from server.kernels import (
    C_FALLBACK,
    C_K_VIOL,
    C_N,
    C_NEWTON_FAIL,
    C_NO_EQUILIBRIUM,
    C_SSE_QF,
    C_SSE_QR,
    cost_batch,
    cost_lockstep,
    lanes_for,
)
from server.mtu import equations as eq

SPR = 10  # steps per row: short rows keep the test fast, the code path is the same


@pytest.fixture(scope="module")
def model():
    return build_m_model()


def _trials(lengths: list[int], seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Trials of the given row counts: co-contraction 0.2-0.6 with a flexor-extensor
    difference, the target a smooth angle (the benign input of test_kernel)."""
    rng = np.random.default_rng(seed)
    e, q = [], []
    for n in lengths:
        t = np.arange(n) * 0.04
        ph = rng.uniform(0, 2 * np.pi)
        c = 0.4 + 0.2 * np.sin(2 * np.pi * 0.3 * t + ph)
        d = 0.015 * np.sin(2 * np.pi * 0.7 * t + ph)
        e.append(np.column_stack([c - d, c + d]))
        q.append(0.3 * np.sin(2 * np.pi * 0.25 * t + ph))
    start = np.cumsum([0, *lengths]).astype(np.int64)
    return np.ascontiguousarray(np.vstack(e)), np.concatenate(q), start


def _perturbed(model, seed: int, scale: float) -> np.ndarray:
    """The default parameters, each scaled by exp(N(0, scale)) (training-like points)."""
    rng = np.random.default_rng(seed)
    return model.p * np.exp(rng.normal(0.0, scale, model.p.shape))


def _assert_same(ref: np.ndarray, got: np.ndarray, rtol: float) -> None:
    # counters are integers: equal; the sums of squares within rtol
    for c in (C_N, C_K_VIOL, C_FALLBACK, C_NEWTON_FAIL, C_NO_EQUILIBRIUM):
        assert got[c] == ref[c], c
    for c in (C_SSE_QF, C_SSE_QR):
        assert abs(got[c] - ref[c]) <= rtol * abs(ref[c]), (c, got[c], ref[c])
    np.testing.assert_allclose(got, ref, rtol=rtol, atol=0.0)


def test_equals_sequential_kernel_on_unequal_trials(model):
    # 5 trials of different lengths in 4 lanes: the fifth is dealt to the first lane
    # that ends; the padding of lanes_for(5) = 8 is masked.
    e, q, st = _trials([23, 9, 17, 30, 12])
    ref = cost_batch(model, e, q, st, SPR)
    for lanes in (4, lanes_for(5), 1):
        _assert_same(ref, cost_lockstep(model, e, q, st, SPR, lanes=lanes), 1e-12)


@pytest.mark.xfail(
    strict=True,
    reason="open: at one training-like point (scale 0.3) the sums of squares differ by "
    "3e-5 relative with equal counters; not yet known whether amplification or a "
    "discrepancy of the flattened copy (docs/kernels.md). lockstep is not the default.",
)
def test_equals_sequential_kernel_at_training_like_parameters(model):
    # Parameters away from the defaults (Newton takes more iterations, the CE may
    # reach its bounds, K may be clamped): the scalar continuation is exercised.
    e, q, st = _trials([20, 20, 20, 20, 20, 20], seed=1)
    hard = 0
    for seed in range(4):
        p = _perturbed(model, seed, 0.3)
        ref = cost_batch(model, e, q, st, SPR, p)
        got = cost_lockstep(model, e, q, st, SPR, p)
        if ref[C_NO_EQUILIBRIUM] > 0:
            assert got[C_NO_EQUILIBRIUM] > 0
            continue
        hard += ref[C_K_VIOL] > 0 or ref[C_FALLBACK] > 0
        # Away from the benign input the closed loop (K clamped, joint limits) amplifies
        # the ~5e-16 differences of each exp/log; measured up to 5e-9 here and 3.3e-8
        # on the whole able training split (docs/kernels.md): the stated tolerance is
        # 1e-7 relative on the sums of squares, i.e. 5e-8 on the RMSE cost.
        _assert_same(ref, got, 1e-7)
    assert hard > 0  # the clamped / fallback paths were exercised


def test_lane_count_does_not_change_the_result(model):
    e, q, st = _trials([15, 15, 15, 15, 15, 15, 15], seed=2)
    a = cost_lockstep(model, e, q, st, SPR, lanes=7)
    for lanes in (1, 2, 8, 12):
        b = cost_lockstep(model, e, q, st, SPR, lanes=lanes)
        # the same per-trial arithmetic; only the order of the sums over trials
        np.testing.assert_allclose(b, a, rtol=1e-14, atol=0.0)


def test_no_equilibrium_rejects_like_the_sequential_kernel(model):
    e, q, st = _trials([10, 10], seed=3)
    p = model.p.copy()
    p[:, eq.I_L_SEE0] *= 3.0  # tendon longer than the MTU: slack, no isometric equilibrium
    assert cost_batch(model, e, q, st, SPR, p)[C_NO_EQUILIBRIUM] > 0
    assert cost_lockstep(model, e, q, st, SPR, p)[C_NO_EQUILIBRIUM] > 0


def test_constants_are_the_shared_ones():
    # the flattened copy reads the shared modules' constants instead of repeating them
    from server.kernels import _lane_mtu

    assert eq.be_step_c.__globals__["BE_MIN_SLOPE"] == _lane_mtu._BE_MIN_SLOPE
    assert _lane_mtu.V_INV_EXPM1_A == 8 and _lane_mtu.V_KIND == 0
