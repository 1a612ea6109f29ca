"""Signal quality: NaN held, dropouts filled, saturation flagged, all counted."""

from __future__ import annotations

import json

import numpy as np
import pytest

from server.features import (
    FLAG_AFTER_GAP,
    FLAG_BACKWARDS,
    FLAG_FILLED,
    FLAG_NAN,
    FLAG_SATURATED,
    FeatureInputError,
    QualityConfig,
    QualityState,
    check_quality,
)

FS = 200.0


def _state(c: int = 2, **kw) -> QualityState:
    return QualityState.initial(QualityConfig(fs_hz=FS, **kw), c)


def _t(n: int, t0: float = 0.0) -> np.ndarray:
    return t0 + np.arange(n) / FS


def test_clean_signal_passes_unchanged() -> None:
    x = np.random.default_rng(0).normal(0, 10, size=(50, 2))
    res, st = check_quality(_t(50), x, _state())
    np.testing.assert_array_equal(res.samples, x)
    np.testing.assert_array_equal(res.t_s, _t(50))
    assert not res.flags.any()
    assert st.report.clean and st.report.n_in == st.report.n_out == 50


def test_nan_holds_last_valid_value_and_is_counted() -> None:
    x = np.array([[1.0, 2.0], [np.nan, 3.0], [np.nan, np.inf], [4.0, 5.0]])
    res, st = check_quality(_t(4), x, _state())
    np.testing.assert_array_equal(res.samples, [[1, 2], [1, 3], [1, 3], [4, 5]])
    assert list(res.flags) == [0, FLAG_NAN, FLAG_NAN, 0]
    assert st.report.n_nan == (2, 1)
    # a NaN at the very start holds 0; across chunks the hold carries over
    res2, st2 = check_quality(_t(2, 1.0), np.array([[np.nan, np.nan], [7.0, 8.0]]), st)
    np.testing.assert_array_equal(res2.samples[0], [4.0, 5.0])
    res0, _ = check_quality(_t(1), np.array([[np.nan, 1.0]]), _state())
    np.testing.assert_array_equal(res0.samples, [[0.0, 1.0]])
    assert st2.report.n_nan == (3, 2)


def test_dropout_is_filled_by_holding_and_counted() -> None:
    t = np.concatenate((_t(5), _t(5, 10 / FS)))  # samples 5..9 missing
    x = np.arange(20.0).reshape(10, 2)
    res, st = check_quality(t, x, _state())
    assert res.samples.shape == (15, 2)
    np.testing.assert_allclose(res.t_s, _t(15), atol=1e-12)
    np.testing.assert_array_equal(res.samples[5:10], np.tile(x[4], (5, 1)))
    assert (res.flags[5:10] == FLAG_FILLED).all() and not res.flags[10:].any()
    r = st.report
    assert (r.n_dropouts, r.n_filled, r.n_unfilled, r.n_in, r.n_out) == (1, 5, 0, 10, 15)


def test_long_gap_fills_up_to_limit_and_flags_the_rest() -> None:
    t = np.concatenate((_t(3), _t(3, 2.0)))  # 2 s gap at 200 Hz: 397 missing
    res, st = check_quality(t, np.ones((6, 1)), _state(1, max_fill_s=0.1))
    assert st.report.n_filled == 20 and st.report.n_unfilled == 397 - 20
    assert res.samples.shape[0] == 26
    first_after = 3 + 20
    assert res.flags[first_after] & FLAG_AFTER_GAP
    assert res.t_s[first_after] == pytest.approx(2.0)


def test_gap_across_chunks_equals_gap_within_a_chunk() -> None:
    t = np.concatenate((_t(4), _t(6, 8 / FS)))
    x = np.random.default_rng(1).normal(size=(10, 2))
    whole, st_w = check_quality(t, x, _state())
    a, st = check_quality(t[:4], x[:4], _state())
    b, st = check_quality(t[4:], x[4:], st)
    np.testing.assert_array_equal(np.concatenate((a.samples, b.samples)), whole.samples)
    np.testing.assert_array_equal(np.concatenate((a.t_s, b.t_s)), whole.t_s)
    assert st.report == st_w.report


def test_saturation_runs_are_flagged_and_counted_once() -> None:
    col = np.array([0, 127, 127, 127, 127, 127, 0, -128, -128, 0], dtype=float)
    x = np.column_stack((col, np.zeros(10)))
    res, st = check_quality(_t(10), x, _state(saturation_run=3))
    # a run of five at the rail: samples 3-5 are the 3rd..5th of the run
    assert [i for i in range(10) if res.flags[i] & FLAG_SATURATED] == [3, 4, 5]
    assert st.report.n_saturated == (3, 0)
    assert st.report.n_saturation_runs == (1, 0)  # the run of two at -128 is too short
    np.testing.assert_array_equal(res.samples, x)  # values kept


def test_saturation_run_spanning_chunks() -> None:
    st = _state(1, saturation_run=3)
    _, st = check_quality(_t(2), np.array([[127.0], [127.0]]), st)
    res, st = check_quality(_t(2, 2 / FS), np.array([[127.0], [127.0]]), st)
    assert list(res.flags & FLAG_SATURATED) == [FLAG_SATURATED, FLAG_SATURATED]
    assert st.report.n_saturated == (2,) and st.report.n_saturation_runs == (1,)


def test_backwards_timestamps_are_counted() -> None:
    t = np.array([0.0, 0.005, 0.004, 0.010])
    res, st = check_quality(t, np.zeros((4, 1)), _state(1))
    assert res.flags[2] & FLAG_BACKWARDS
    assert st.report.n_backwards == 1
    json.dumps(st.report.to_dict())  # recordable


def test_shape_errors() -> None:
    with pytest.raises(FeatureInputError, match="shapes"):
        check_quality(_t(3), np.zeros((3, 3)), _state(2))
    with pytest.raises(FeatureInputError, match="finite"):
        check_quality(np.array([0.0, np.nan]), np.zeros((2, 2)), _state(2))


@pytest.mark.parametrize("rails", [True, False])
def test_short_clean_chunks_take_the_shortcut_and_equal_the_general_path(
    rails: bool, monkeypatch
) -> None:
    """The engine's chunks of one or two samples (and some of six), mostly clean, with a
    NaN, a gap, a backward step, a repeated time and a run at the rail among them: chunk by chunk,
    check_quality (whose clean chunks skip the general path) gives what the general path
    alone gives."""
    from server.features import _quality

    kw = {} if rails else {"rail_lo": None, "rail_hi": None}
    rng = np.random.default_rng(3)
    chunks: list[tuple[np.ndarray, np.ndarray]] = []
    t0 = 0.0
    for i in range(120):
        n = (1, 2, 6)[i % 3]  # the engine's 1-2 samples, and a longer chunk
        t = t0 + np.arange(n) / FS
        x = rng.normal(0, 10, size=(n, 2))
        if i == 30:
            x[0, 1] = np.nan
        if i == 50:
            t = t + 0.05  # a dropout before this chunk
        if i == 70:
            t = t - 0.02  # a backward step
        if i in (80, 85):  # a repeated timestamp, in a long and in a short chunk
            t = float(chunks[-1][0][-1]) + np.arange(n) / FS
        if 90 <= i < 94:
            x[:, 0] = 127.0  # a run at the rail over chunks, ended by the next chunk
        chunks.append((t, x))
        t0 = float(t[-1]) + 1 / FS

    real = _quality._clean_chunk
    taken = []

    def counting(t, x, state):
        out = real(t, x, state)
        taken.append(out is not None)
        return out

    def run(shortcut) -> list:
        monkeypatch.setattr(_quality, "_clean_chunk", shortcut)
        st, outs = _state(**kw), []
        for t, x in chunks:
            res, st = check_quality(t, x, st)
            outs.append((res, st))
        return outs

    general = run(lambda t, x, state: None)
    fast = run(counting)
    assert sum(taken) > 100 and not all(taken)  # most chunks are clean, not all
    for (r1, s1), (r2, s2) in zip(fast, general, strict=True):
        np.testing.assert_array_equal(r1.t_s, r2.t_s)
        np.testing.assert_array_equal(r1.samples, r2.samples)
        np.testing.assert_array_equal(r1.flags, r2.flags)
        assert r1.flags.dtype == r2.flags.dtype
        assert s1.report == s2.report and s1.last_t_s == s2.last_t_s
        np.testing.assert_array_equal(s1.last, s2.last)
        np.testing.assert_array_equal(s1.run, s2.run)
