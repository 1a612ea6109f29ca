"""The virtual participant behind the EmgSource interface (server.participants._source)."""

from __future__ import annotations

import json
import math
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from server.acquisition import SourceStateError, TickEmgSynth
from server.acquisition._synth_stream import MAX_FUSED_SAMPLES
from server.features import FeatureConfig, features_batch
from server.participants import (
    ProfileError,
    ScreenView,
    VirtualParticipantSource,
    get_profile,
    make_individual,
    make_virtual_source,
)
from server.participants import _source as source_module
from server.participants._source import MOCAP_CAPACITY
from server.runtime._sources import make_source


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _source(
    profile: str = "able", seed: int = 0, screen=None
) -> tuple[VirtualParticipantSource, Clock]:  # type: ignore[no-untyped-def]
    clock = Clock()
    src = VirtualParticipantSource(make_individual(get_profile(profile), seed), screen, clock=clock)
    return src, clock


def _collect(src: VirtualParticipantSource, clock: Clock, steps_ms: list[int]):  # type: ignore[no-untyped-def]
    ts, xs, mocap = [], [], []
    k = 0
    for dk in steps_ms:
        k += dk
        clock.t = k * 0.001
        chunk = src.read()
        ts.append(chunk.t_s)
        xs.append(chunk.samples)
        mocap += src.drain_mocap()
    return np.concatenate(ts), np.concatenate(xs), mocap


def test_life_cycle_and_description() -> None:
    src, clock = _source()
    with pytest.raises(SourceStateError):
        src.read()
    src.start()
    assert src.fs_hz == 200.0 and src.n_channels == 8
    assert src.channel_names == tuple(f"ch{i}" for i in range(1, 9))
    json.dumps(src.describe())
    clock.t = 0.5
    assert src.read().n_samples == 100  # 0 .. 0.495 s in packets of 2
    src.stop()
    clock.t = 1.0
    assert src.read().n_samples == 0
    kinds = [e.kind for e in src.drain_events()]
    assert kinds == ["connected", "stopped"]


def test_output_does_not_depend_on_how_often_it_is_read() -> None:
    screen = lambda: ScreenView(cursor_rad=0.0, target_rad=math.radians(20))  # noqa: E731
    a, ca = _source(screen=screen)
    b, cb = _source(screen=screen)
    a.start()
    b.start()
    ta, xa, ma = _collect(a, ca, [1] * 3000)
    rng = np.random.default_rng(0)
    steps = [int(x) for x in rng.integers(1, 40, size=140)]  # ~2800 ms in irregular reads
    steps.append(3000 - sum(steps))
    assert steps[-1] > 0
    tb, xb, mb = _collect(b, cb, steps)
    assert np.array_equal(ta, tb) and np.array_equal(xa, xb)
    assert ma == mb and len(ma) == 301  # 100 Hz from t = 0 to 3 s
    assert a.true_angle == b.true_angle
    np.testing.assert_allclose(np.diff(ta), 0.005, rtol=0, atol=1e-9)
    assert np.array_equal(xa, np.rint(xa)) and xa.min() >= -128 and xa.max() <= 127


def test_a_long_gap_between_reads_gives_the_same_stream() -> None:
    """Reads of 1 ms against reads with gaps of 0.6 and 2 s (more ticks than the source's
    first drives buffer of 256 rows: it grows): the same EMG, wrist and motion capture."""
    screen = lambda: ScreenView(cursor_rad=None, target_rad=math.radians(-15))  # noqa: E731
    a, ca = _source(seed=3, screen=screen)
    b, cb = _source(seed=3, screen=screen)
    a.start()
    b.start()
    ta, xa, ma = _collect(a, ca, [1] * 4000)
    tb, xb, mb = _collect(b, cb, [16] * 50 + [600, 3, 2000, 597])
    assert np.array_equal(ta, tb) and np.array_equal(xa, xb)
    assert ma == mb and a.true_angle == b.true_angle


def test_the_emg_numpy_path_gives_the_same_reads(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without a verified fused mixing form (another BLAS) a read's EMG takes
    ``TickEmgSynth``'s numpy path after the compiled ticks: the same samples, wrist and
    latest motion-capture sample as the fused read."""
    screen = lambda: ScreenView(cursor_rad=0.01, target_rad=math.radians(25))  # noqa: E731
    a, ca = _source(seed=5, screen=screen)
    a.start()
    ta, xa, ma = _collect(a, ca, [16] * 300)
    numpy_only = np.full(MAX_FUSED_SAMPLES + 1, -1, dtype=np.int64)
    monkeypatch.setattr(source_module, "TickEmgSynth", partial(TickEmgSynth, forms=numpy_only))
    b, cb = _source(seed=5, screen=screen)
    b.start()
    assert np.array_equal(b._emg.kernel_args()[7], numpy_only)  # the numpy path it is
    tb, xb, mb = _collect(b, cb, [16] * 300)
    assert np.array_equal(ta, tb) and np.array_equal(xa, xb) and ta.shape[0] > 900
    assert ma == mb and a.true_angle == b.true_angle
    assert a.measured_angle == b.measured_angle is not None


def test_motion_capture_kept_for_a_consumer_is_bounded() -> None:
    """Nobody drains the motion capture in a session (the runtime reads only
    ``measured_angle``), so the source keeps the latest ``MOCAP_CAPACITY`` samples and
    counts the older ones as dropped, instead of every sample of the session; what it
    keeps are the very samples a consumer draining at every read gets last."""
    screen = lambda: ScreenView(cursor_rad=0.0, target_rad=math.radians(10))  # noqa: E731
    kept, ck = _source(seed=4, screen=screen)
    drained, cd = _source(seed=4, screen=screen)
    kept.start()
    drained.start()
    every: list[tuple[float, float, float]] = []
    n_ticks = 1000 * (MOCAP_CAPACITY // 100 + 5)  # 100 Hz: about 500 samples past it
    for k in range(16, n_ticks + 1, 16):
        ck.t = cd.t = k * 0.001
        kept.read()
        drained.read()
        every += drained.drain_mocap()
    late = kept.drain_mocap()
    assert len(late) == MOCAP_CAPACITY and late == every[-MOCAP_CAPACITY:]
    assert kept.mocap_dropped == len(every) - MOCAP_CAPACITY > 400
    assert drained.mocap_dropped == 0
    assert kept.drain_mocap() == []
    ck.t = cd.t = (n_ticks + 100) * 0.001
    kept.read()
    drained.read()
    assert kept.drain_mocap() == drained.drain_mocap() and kept.measured_angle is not None


def test_a_small_motion_capture_bound() -> None:
    clock = Clock()
    ind = make_individual(get_profile("able"), 0)
    src = VirtualParticipantSource(ind, None, clock=clock, mocap_capacity=5)
    ref = VirtualParticipantSource(ind, None, clock=clock)
    src.start()
    ref.start()
    clock.t = 0.1  # samples at 0, 10, .., 100 ms: 11
    src.read()
    ref.read()
    assert src.drain_mocap() == ref.drain_mocap()[-5:] and src.mocap_dropped == 6
    with pytest.raises(ValueError, match="mocap_capacity"):
        VirtualParticipantSource(ind, None, clock=clock, mocap_capacity=0)


def test_reaching_a_flexion_target_shows_on_the_flexor_channel() -> None:
    """Holding +45 deg (ideal decoder): channel 8 (flexor) RMS above its rest level, and
    above channel 4 (extensor)."""
    state = {"target": None}
    src, clock = _source()
    src.attach_screen(lambda: (src.true_angle[0], state["target"]))
    src.start()
    _, x1, _ = _collect(src, clock, [1] * 2000)  # rest
    state["target"] = math.radians(45)
    _, x2, _ = _collect(src, clock, [1] * 4000)
    assert abs(math.degrees(src.true_angle[0]) - 45) < 3
    cfg = FeatureConfig(fs_hz=200.0, band_hz=(20.0, 95.0))
    rest, _ = features_batch(x1, cfg)
    hold, _ = features_batch(x2[-400:], cfg)
    assert hold[:, 7].mean() > 1.5 * rest[:, 7].mean()
    assert hold[:, 7].mean() > hold[:, 3].mean()


def test_measured_angle_and_mocap_stream() -> None:
    src, clock = _source(seed=2)
    src.attach_screen(lambda: (src.true_angle[0], math.radians(-20)))
    src.start()
    _, _, mocap = _collect(src, clock, [1] * 2000)
    fe, _ = src.measured_angle  # type: ignore[misc]
    q, q_urd = src.true_angle
    noise = src.participant.mocap_noise_rad
    assert abs(fe - (q + src.participant.urd_leak * q_urd)) < 5 * noise + 0.002
    t = np.array([m[0] for m in mocap])
    np.testing.assert_allclose(np.diff(t), 0.01, rtol=0, atol=1e-9)
    amp, c2 = _source("amputee")
    amp.start()
    c2.t = 0.1
    amp.read()
    assert amp.measured_angle is None  # no wrist to measure: the angle source is the cue


def test_follows_a_cue_on_the_screen_like_in_acquisition() -> None:
    state = {"t": 0.0}

    def screen() -> ScreenView:
        t = state["t"]
        cue = math.radians(30) * math.sin(2 * math.pi * 0.25 * max(0.0, t - 1.0))
        return ScreenView(cue_rad=(cue, 0.0), instruction="stiff")

    src, clock = _source(seed=1)
    src.attach_screen(screen)
    src.start()
    q, cue = [], []
    for k in range(1, 9000):
        clock.t = state["t"] = k * 0.001
        src.read()
        q.append(src.true_angle[0])
        cue.append(screen().cue_rad[0])  # type: ignore[index]
    q_a, cue_a = np.array(q), np.array(cue)
    lags = range(0, 400, 10)
    best = max(
        lags, key=lambda lag: np.corrcoef(cue_a[2000:8000], q_a[2000 + lag : 8000 + lag])[0, 1]
    )
    corr = np.corrcoef(cue_a[2000:8000], q_a[2000 + best : 8000 + best])[0, 1]
    assert 100 <= best <= 350 and corr > 0.97  # ms; human-like lag, close tracking
    assert src.cocontraction == pytest.approx(
        src.participant.follow.cocontraction["stiff"], rel=1e-3
    )


def test_factory_settings_and_runtime_integration(tmp_path: Path) -> None:
    clock = Clock()
    src = make_virtual_source({"profile": "amputee", "seed": 3, "strategy": "adapts_impedance"},
                              clock=clock)  # fmt: skip
    assert src.participant.profile == "amputee" and src.strategy.adapts_impedance
    with pytest.raises(ProfileError, match="unknown field"):
        make_virtual_source({"colour": "blue"}, clock=clock)
    with pytest.raises(ProfileError, match="profile"):
        make_virtual_source({"profile": "ghost"}, clock=clock)
    custom = make_virtual_source({"strategy": {"name": "calm", "baseline_cocontraction": 0.1}})
    assert custom.strategy.baseline_cocontraction == 0.1
    # the runtime's source factory (kind "virtual") builds it from a session's settings
    rt = make_source("virtual", {"profile": "able", "seed": 5}, clock, tmp_path)
    assert isinstance(rt, VirtualParticipantSource) and rt.participant.seed == 5
    rt.start()
    clock.t = 0.2
    assert rt.read().n_samples == 40
