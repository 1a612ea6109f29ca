"""The branch-free exp/expm1/log/sin/cos of server.kernels._vmath against math (libm)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from server.kernels._vmath import vexp, vexpm1, vlog, vsincos


@njit(cache=True, error_model="numpy")
def _all(x: np.ndarray, out: np.ndarray) -> None:
    for i in range(x.shape[0]):
        out[0, i] = vexp(x[i])
        out[1, i] = vexpm1(x[i])
        out[2, i] = vlog(x[i])
        s, c = vsincos(x[i])
        out[3, i] = s
        out[4, i] = c


def _eval(x: np.ndarray) -> np.ndarray:
    out = np.empty((5, x.size))
    _all(np.ascontiguousarray(x, dtype=np.float64), out)
    return out


def _ref(fn, x: np.ndarray) -> np.ndarray:
    def one(v: float) -> float:
        try:
            return fn(v)
        except (OverflowError, ValueError):
            return math.inf if fn in (math.exp, math.expm1) and v > 0 else math.nan

    return np.array([one(float(v)) for v in x])


@pytest.fixture(scope="module")
def samples() -> np.ndarray:
    rng = np.random.default_rng(0)
    return np.concatenate(
        [
            rng.uniform(-40.0, 40.0, 4000),
            rng.uniform(-1.0, 1.0, 2000),
            rng.uniform(-745.0, 709.0, 2000),
            rng.uniform(-1e-6, 1e-6, 500),
        ]
    )


def _rel(a: np.ndarray, r: np.ndarray) -> float:
    m = np.isfinite(r) & (r != 0.0)
    return float(np.max(np.abs(a[m] - r[m]) / np.abs(r[m])))


def test_exp_and_expm1_within_a_few_ulp(samples):
    out = _eval(samples)
    # libm is correctly rounded to ~0.5 ulp; ours adds one rounding of the polynomial
    # and of the scaling: <= ~2 ulp (measured 5e-16).
    assert _rel(out[0], _ref(math.exp, samples)) < 1e-15
    assert _rel(out[1], _ref(math.expm1, samples)) < 1e-15


def test_exp_special_values_as_libm():
    x = np.array([0.0, -0.0, 709.78, 710.0, 1e300, -745.2, -746.0, -1e300, np.inf, -np.inf])
    out = _eval(x)
    ref = _ref(math.exp, x)
    # subnormal results (-745.2) may differ in their last bits; zeros and infs are exact
    np.testing.assert_array_equal(out[0][np.abs(ref) != 5e-324], ref[np.abs(ref) != 5e-324])
    assert np.isnan(_eval(np.array([np.nan]))[0, 0])
    assert _eval(np.array([-1e300]))[1, 0] == -1.0
    assert _eval(np.array([1e300]))[1, 0] == math.inf


def test_expm1_near_zero_keeps_relative_accuracy():
    # where exp(x) - 1 would cancel (the activation shape at a_min: x ~ -0.005)
    x = np.array([1e-12, -1e-12, -0.005, 0.3, -0.3, -3.0])
    out = _eval(x)
    assert _rel(out[1], _ref(math.expm1, x)) < 5e-16


def test_log_within_an_ulp_and_special_values():
    rng = np.random.default_rng(1)
    x = np.concatenate([10.0 ** rng.uniform(-300, 300, 3000), rng.uniform(0.5, 2.0, 2000)])
    x = np.concatenate([x, [1.0, 2.0, 1e-310, 5e-324, 1.0 + 2**-52, 1.0 - 2**-53]])
    out = _eval(x)
    assert _rel(out[2], _ref(math.log, x)) < 5e-16
    special = _eval(np.array([0.0, -1.0, np.inf, np.nan]))[2]
    assert special[0] == -math.inf
    assert np.isnan(special[1])
    assert special[2] == math.inf
    assert np.isnan(special[3])


def test_sin_cos_absolute_error_in_the_joint_range():
    # joint angles: |q| < pi/2 in practice; checked well beyond (the reduction by
    # pi/2 in three parts is exact for |k| < 2^20)
    rng = np.random.default_rng(2)
    x = np.concatenate([rng.uniform(-4.0, 4.0, 4000), rng.uniform(-1e4, 1e4, 2000)])
    out = _eval(x)
    assert np.max(np.abs(out[3] - np.sin(x))) < 4e-16
    assert np.max(np.abs(out[4] - np.cos(x))) < 4e-16
    small = np.abs(x) < 1.5
    assert _rel(out[3][small], np.sin(x[small])) < 1e-15
    assert _rel(out[4][small], np.cos(x[small])) < 1e-15
    assert np.all(np.isnan(_eval(np.array([np.nan]))[3:, 0]))
