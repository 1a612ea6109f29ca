"""LivePipeline equals check_quality followed by features_stream, bit for bit.

The reference is the chain the runtime's front end ran per read before the
compiled fast path (commit 1753aa1, server/runtime/_frontend.py ``_read_once``):
``check_quality``, then ``features_stream`` on the cleaned samples when there are
any. Streams mix clean engine-sized chunks with every case the quality stage
handles (NaN, inf, short and long gaps, backward steps, rail values), and bad
input that both must refuse with the same error.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from server.features import (
    BandClampWarning,
    FeatureConfig,
    FeatureInputError,
    FeatureState,
    LivePipeline,
    QualityConfig,
    QualityState,
    check_quality,
    features_stream,
)

FS = 200.0


def _reference(
    t: np.ndarray, x: np.ndarray, q: QualityState, f: FeatureState
) -> tuple[np.ndarray, np.ndarray, QualityState, FeatureState]:
    clean, q = check_quality(t, x, q)
    rows, times = np.zeros((0, x.shape[1])), np.zeros(0)
    if clean.samples.shape[0]:
        rows, times, f = features_stream(clean.samples, f, t_s=clean.t_s)
    return rows, times, q, f


def _same_quality(a: QualityState, b: QualityState) -> None:
    assert a.config is b.config
    assert a.last.tobytes() == b.last.tobytes()
    assert a.last_t_s == b.last_t_s
    assert a.run.tobytes() == b.run.tobytes()
    assert a.report == b.report


def _same_features(a: FeatureState, b: FeatureState) -> None:
    assert (a.config, a.n_channels, a.design, a.n_seen, a.t0_s) == (
        b.config,
        b.n_channels,
        b.design,
        b.n_seen,
        b.t0_s,
    )
    assert (a.zi is None) == (b.zi is None)
    if a.zi is not None and b.zi is not None:
        assert a.zi.tobytes() == np.ascontiguousarray(b.zi).tobytes()
    assert a.ring.tobytes() == b.ring.tobytes()


def _stream(seed: int, n_chunks: int, c: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Chunks (t_s (n,), samples (n, c)): mostly clean 2-4 sample reads, with faults."""
    rng = np.random.default_rng(seed)
    out, k = [], 0
    for _ in range(n_chunks):
        n = int(rng.choice([0, 1, 2, 3, 4, 2, 2, 4, 9, 40]))
        t = 3.0 + (k + np.arange(n)) / FS
        x = np.clip(np.rint(rng.normal(0.0, 30.0, size=(n, c))), -127.0, 126.0)
        k += n
        fault = rng.uniform()
        if n and fault < 0.03:
            x[rng.integers(n), rng.integers(c)] = rng.choice([np.nan, np.inf, -np.inf])
        elif n and fault < 0.06:
            x[rng.integers(n) :, rng.integers(c)] = rng.choice([-128.0, 127.0])  # at a rail
        elif fault < 0.08:
            k += int(rng.choice([1, 3, 150]))  # a gap (filled, or partly unfilled)
            t = 3.0 + (k + np.arange(n)) / FS
            k += 0
        elif n > 1 and fault < 0.09:
            t[-1] = t[0] - 0.001  # a backward step
        elif n and fault < 0.10:
            t = t + rng.uniform(-0.3, 0.3) / FS  # jitter within the gap tolerance
        out.append((t, x))
    return out


CASES = {
    "myo": (QualityConfig(fs_hz=FS), FeatureConfig(fs_hz=FS)),
    "no filter": (QualityConfig(fs_hz=FS), FeatureConfig(fs_hz=FS, band_hz=None)),
    "no rails": (QualityConfig(fs_hz=FS, rail_lo=None, rail_hi=None), FeatureConfig(fs_hz=FS)),
    "upper rail": (
        QualityConfig(fs_hz=FS, rail_lo=None, saturation_run=1),
        FeatureConfig(fs_hz=FS, band_hz=(10.0, 60.0), window_s=0.05, step_s=0.005),
    ),
}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_live_pipeline_equals_quality_then_features(case: str, seed: int) -> None:
    qc, fc = CASES[case]
    c = 8
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BandClampWarning)
        f_ref = FeatureState.initial(fc, c, t0_s=0.25)
    q_ref = QualityState.initial(qc, c)
    live = LivePipeline(q_ref, f_ref)
    pick = np.random.default_rng(seed + 100)
    for i, (t, x) in enumerate(_stream(seed, 3000, c)):
        rows, times = live.process(t, x)
        rows_r, times_r, q_ref, f_ref = _reference(t, x, q_ref, f_ref)
        assert rows.shape == rows_r.shape and rows.tobytes() == rows_r.tobytes(), i
        assert times.tobytes() == times_r.tobytes(), i
        if pick.uniform() < 0.05:  # reading the states mid-stream changes nothing
            _same_quality(live.quality, q_ref)
            _same_features(live.features, f_ref)
    _same_quality(live.quality, q_ref)
    _same_features(live.features, f_ref)


def test_bad_input_is_refused_as_by_the_pure_functions() -> None:
    qc, fc = CASES["myo"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BandClampWarning)
        f = FeatureState.initial(fc, 2)
    live = LivePipeline(QualityState.initial(qc, 2), f)
    live.process(np.arange(4) / FS, np.ones((4, 2)))
    before_q, before_f = live.quality, live.features
    for t, x in (
        (np.array([0.03, np.nan]), np.ones((2, 2))),  # non-finite time
        (np.arange(3) / FS + 1, np.ones((3, 3))),  # wrong channel count
        (np.arange(2) / FS + 1, np.ones((3, 2))),  # times and samples disagree
        (np.arange(2) / FS + 1, np.ones(2)),  # not (n, c)
    ):
        with pytest.raises(FeatureInputError) as live_err:
            live.process(t, x)
        with pytest.raises(FeatureInputError) as ref_err:
            _reference(t, x, before_q, before_f)
        assert str(live_err.value) == str(ref_err.value)
    assert live.quality is before_q and live.features is before_f


def test_states_handed_out_are_never_changed() -> None:
    qc, fc = CASES["myo"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BandClampWarning)
        f = FeatureState.initial(fc, 8)
    live = LivePipeline(QualityState.initial(qc, 8), f)
    chunks = _stream(7, 400, 8)
    q_ref, f_ref = live.quality, live.features
    for t, x in chunks[:200]:
        live.process(t, x)
        _, _, q_ref, f_ref = _reference(t, x, q_ref, f_ref)
    q, f = live.quality, live.features
    assert f.zi is not None
    saved = (q.last.copy(), q.run.copy(), q.report, f.zi.copy(), f.ring.copy(), f.n_seen)
    for t, x in chunks[200:]:
        x_copy = x.copy()
        live.process(t, x)
        _, _, q_ref, f_ref = _reference(t, x_copy, q_ref, f_ref)
        x[:] = 1e6  # the caller reuses its buffer: the pipeline kept its own copy
    _same_quality(live.quality, q_ref)
    _same_features(live.features, f_ref)
    assert live.features.n_seen > f.n_seen
    assert q.last.tobytes() == saved[0].tobytes() and q.run.tobytes() == saved[1].tobytes()
    assert q.report == saved[2] and f.n_seen == saved[5]
    assert f.zi.tobytes() == saved[3].tobytes() and f.ring.tobytes() == saved[4].tobytes()


def test_clean_reads_take_the_compiled_path(monkeypatch: pytest.MonkeyPatch) -> None:
    # Only the first read (no filter state yet) and the faulty ones go the general way.
    import server.features._live as live_mod

    calls: list[int] = []
    real = live_mod.check_quality

    def counting(t: np.ndarray, x: np.ndarray, q: QualityState):  # type: ignore[no-untyped-def]
        calls.append(x.shape[0])
        return real(t, x, q)

    monkeypatch.setattr(live_mod, "check_quality", counting)
    qc, fc = CASES["no rails"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BandClampWarning)
        live = LivePipeline(QualityState.initial(qc, 2), FeatureState.initial(fc, 2))
    x = np.random.default_rng(0).normal(size=(400, 2))
    for i in range(0, 400, 2):
        live.process(np.arange(i, i + 2) / FS, x[i : i + 2])
    live.process(np.array([5.0]), np.array([[np.nan, 0.0]]))  # a gap and a NaN
    assert calls == [2, 1]
    assert live.quality.report.n_in == 401 and live.quality.report.n_dropouts == 1
