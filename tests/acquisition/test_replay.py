"""Replay of real Myo recordings (LibEMG test data, tests/data/myo) and features."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from server.acquisition import ConnectionState, ReplaySource, load_emg_csv
from server.features import (
    BandClampWarning,
    FeatureConfig,
    FeatureState,
    Normalizer,
    QualityConfig,
    QualityState,
    check_quality,
    features_batch,
    features_stream,
)

from ._xdf_writer import write_xdf
from .conftest import FakeClock

FILES = ("R_0_C_2_EMG.csv", "R_0_C_3_EMG.csv", "R_2_C_4_EMG.csv")


def _play(src: ReplaySource, clock: FakeClock, dt: float):
    src.start()
    chunks = []
    while src.state is ConnectionState.STREAMING:
        chunks.append(src.read())
        clock.advance(dt)
    return chunks


def test_realtime_replay_delivers_every_sample_once_in_time(myo_dir: Path, clock) -> None:
    path = myo_dir / FILES[1]
    _, x = load_emg_csv(path, 200.0)
    src = ReplaySource.from_csv(path, 200.0, clock=clock)
    chunks = _play(src, clock, 0.013)
    for c in chunks:  # nothing is ahead of the clock
        assert c.n_samples == 0 or c.t_s[-1] <= clock.t_s + 1e-9
    t = np.concatenate([c.t_s for c in chunks])
    np.testing.assert_array_equal(np.concatenate([c.samples for c in chunks]), x)
    np.testing.assert_allclose(t, 100.0 + np.arange(600) / 200.0)
    assert [e.kind for e in src.drain_events()] == ["connected", "ended"]
    assert json.loads(json.dumps(src.describe()))["kind"] == "replay"


def test_fast_replay_and_loop(myo_dir: Path, clock) -> None:
    src = ReplaySource.from_csv(myo_dir / FILES[0], 200.0, realtime=False, max_chunk=256)
    src.start()
    sizes = []
    while src.state is ConnectionState.STREAMING:
        sizes.append(src.read().n_samples)
    assert sizes == [256, 256, 88]
    looped = ReplaySource.from_csv(myo_dir / FILES[0], 200.0, clock=clock, loop=True)
    looped.start()
    clock.advance(6.5)  # two passes of 3 s and a bit
    c = looped.read()
    assert c.n_samples == 1301
    np.testing.assert_allclose(np.diff(c.t_s), 0.005, atol=1e-9)  # times continue


def test_xdf_replay(tmp_path: Path, clock) -> None:
    x = np.arange(80.0).reshape(10, 8)
    t = 50.0 + np.arange(10) / 200.0
    t[6:] += 0.05  # a 10-sample dropout in the recording is kept
    write_xdf(
        tmp_path / "r.xdf", [{"name": "E", "type": "EMG", "fs_hz": 200, "t_s": t, "samples": x}]
    )
    src = ReplaySource.from_xdf(tmp_path / "r.xdf", realtime=False)
    src.start()
    c = src.read()
    np.testing.assert_array_equal(c.samples, x)
    np.testing.assert_allclose(c.t_s, t - 50.0, atol=1e-9)
    _, q = check_quality(c.t_s, c.samples, QualityState.initial(QualityConfig(fs_hz=200.0), 8))
    assert q.report.n_dropouts == 1 and q.report.n_filled == 10


@pytest.mark.parametrize("name", FILES)
def test_real_recordings_through_replay_and_streaming_features(
    myo_dir: Path, clock: FakeClock, name: str
) -> None:
    path = myo_dir / name
    src = ReplaySource.from_csv(path, 200.0, clock=clock)
    cfg = FeatureConfig(fs_hz=200.0)
    with pytest.warns(BandClampWarning) as record:
        fstate = FeatureState.initial(cfg, 8)
    assert len(record) == 1  # one warning per pipeline, not per chunk
    qstate = QualityState.initial(QualityConfig(fs_hz=200.0), 8)
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no further warning while streaming
        for chunk in _play(src, clock, 0.01):
            clean, qstate = check_quality(chunk.t_s, chunk.samples, qstate)
            r, _, fstate = features_stream(clean.samples, fstate, t_s=clean.t_s)
            rows.append(r)
    rows = np.concatenate(rows)
    _, x = load_emg_csv(path, 200.0)
    batch, _ = features_batch(x, cfg, design=fstate.design)
    np.testing.assert_allclose(rows, batch, atol=1e-12)
    assert rows.shape == (72, 8)
    # plausible: finite, positive, below the int8 full scale
    assert np.isfinite(rows).all() and rows.min() > 0 and rows.max() < 128
    assert qstate.report.n_nan == (0,) * 8 and qstate.report.n_dropouts == 0


def test_plausible_levels_and_normalisation(myo_dir: Path) -> None:
    cfg = FeatureConfig(fs_hz=200.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        feats = {n: features_batch(load_emg_csv(myo_dir / n, 200.0)[1], cfg)[0] for n in FILES}
    rest, c3, c4 = (feats[n].mean(axis=0) for n in FILES)
    # class 2 is the low-activity gesture: a few counts at most on every channel
    assert rest.max() < 4.0
    assert c3[1:3].min() > 5 * rest[1:3].max()  # channels 2-3 active in class 3
    assert c4[5:8].min() > 3 * rest[5:8].max()  # channels 6-8 active in class 4
    norm = Normalizer.fit(np.concatenate([feats[n] for n in FILES]))
    u = norm.apply(feats[FILES[1]])
    assert u.min() >= norm.floor and u.max() <= 1.0
    assert u[:, [3, 7]].shape == (72, 2)  # the paper's channels 4 and 8
