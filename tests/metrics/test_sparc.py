"""SPARC against the authors' reference values and its invariances."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from server.metrics import MeasureUndefinedWarning, MetricsInputError, sparc

# Reference values: authors' code github siva82kb/SPARC (scripts/smoothness.py,
# sparc(movement, fs, padlevel=4, fc=10.0, amp_th=0.05), numpy 2.4), via
# reference/measures.md. Printed to 6 decimals there, hence the 1e-6 tolerance.
REF_TOL = 1e-6


def _min_jerk_speed(T_s: float, fs_hz: float) -> np.ndarray:
    t = np.arange(0.0, T_s + 1e-12, 1.0 / fs_hz)
    tau = t / T_s
    return 30 * tau**2 - 60 * tau**3 + 30 * tau**4


def _gauss(t: np.ndarray, c: float, T: float) -> np.ndarray:
    return np.exp(-((5 * (t - c) / T) ** 2))


def test_gaussian_bell() -> None:
    t = np.arange(-1, 1, 0.01)
    assert t.size == 200
    assert sparc(np.exp(-5 * t**2), 100.0) == pytest.approx(-1.414031, abs=REF_TOL)


@pytest.mark.parametrize(("T_s", "n"), [(1.0, 101), (2.0, 201)])
def test_minimum_jerk(T_s: float, n: int) -> None:
    v = _min_jerk_speed(T_s, 100.0)
    assert v.size == n
    assert sparc(v, 100.0) == pytest.approx(-1.405829, abs=REF_TOL)


def test_two_submovements() -> None:
    t = np.arange(0, 1.5, 0.01)
    assert t.size == 150
    v = _gauss(t, 0.25, 0.5) + _gauss(t, 1.25, 0.5)
    assert sparc(v, 100.0) == pytest.approx(-5.594582, abs=REF_TOL)


def test_time_scale_invariance() -> None:
    # Same shape, 1 s and 2 s long (reference table rows 2 and 3 agree to 1e-6).
    assert sparc(_min_jerk_speed(1.0, 100.0), 100.0) == pytest.approx(
        sparc(_min_jerk_speed(2.0, 100.0), 100.0), abs=REF_TOL
    )


def test_all_zero_speed_is_nan_with_reason() -> None:
    with pytest.warns(MeasureUndefinedWarning, match="zero everywhere"):
        assert np.isnan(sparc(np.zeros(50), 100.0))


# amp_th = 0 (no amplitude threshold: the band is every bin up to fc). Values printed by
# the authors' code (siva82kb/SPARC scripts/smoothness.py at 3650934, numpy 2.4.6) with
# amp_th=0.0 and the default padlevel=4, fc=10.0, to 6 decimals, hence REF_TOL.
def test_no_amplitude_threshold_gaussian_bell() -> None:
    t = np.arange(-1, 1, 0.01)
    assert sparc(np.exp(-5 * t**2), 100.0, amp_th=0.0) == pytest.approx(-1.860651, abs=REF_TOL)


def test_no_amplitude_threshold_minimum_jerk() -> None:
    v = _min_jerk_speed(1.0, 100.0)
    assert sparc(v, 100.0, amp_th=0.0) == pytest.approx(-1.869450, abs=REF_TOL)


def test_no_amplitude_threshold_two_submovements() -> None:
    t = np.arange(0, 1.5, 0.01)
    v = _gauss(t, 0.25, 0.5) + _gauss(t, 1.25, 0.5)
    assert sparc(v, 100.0, amp_th=0.0) == pytest.approx(-5.980531, abs=REF_TOL)


def test_single_bin_band_is_nan() -> None:
    # fs/nfft = 1000/32 Hz > fc = 10 Hz: only the DC bin lies below fc.
    with pytest.warns(MeasureUndefinedWarning, match="single frequency bin"):
        assert np.isnan(sparc(np.ones(2), 1000.0, padlevel=4))


@pytest.mark.parametrize(
    ("speed", "kwargs", "match"),
    [
        ([1.0, np.nan, 2.0], {}, "non-finite"),
        ([[1.0, 2.0]], {}, "1-D"),
        ([1.0], {}, "at least 2"),
        ([1.0, 2.0], {"fs_hz": 0.0}, "fs_hz"),
        ([1.0, 2.0], {"padlevel": -1}, "padlevel"),
        ([1.0, 2.0], {"amp_th": -0.01}, "amp_th"),
        ([1.0, 2.0], {"amp_th": 1.5}, "amp_th"),
    ],
)
def test_bad_input(speed: list, kwargs: dict, match: str) -> None:
    args = {"fs_hz": 100.0} | kwargs
    with pytest.raises(MetricsInputError, match=match):
        sparc(speed, **args)


_speeds = arrays(
    np.float64,
    st.integers(2, 300),
    elements=st.floats(0.0, 10.0, allow_nan=False, allow_infinity=False),
).filter(lambda a: a.max() > 1e-3)


@settings(deadline=None, max_examples=100)
@given(v=_speeds, scale=st.floats(1e-3, 1e3))
def test_amplitude_invariance(v: np.ndarray, scale: float) -> None:
    # The spectrum is normalised by its maximum, so scaling the speed changes nothing
    # (up to float rounding of the normalisation).
    assert sparc(scale * v, 100.0) == pytest.approx(sparc(v, 100.0), rel=1e-9, abs=1e-9)


@settings(deadline=None, max_examples=100)
@given(v=_speeds)
def test_arc_length_at_least_one(v: np.ndarray) -> None:
    # The frequency increments alone sum to 1 (normalised band), so SPARC <= -1.
    assert sparc(v, 100.0) <= -1.0 + 1e-12
