"""Synthetic training datasets: the stored format, determinism and what the signals show.

The format is the dataset contract of the project (streams emg ch1..ch8, angle
q_fe_rad/q_urd_rad, cue cue_fe_rad/cue_urd_rad; rep_start/rep_end events with
index, axis, cocontraction, block; meta emg_fs_hz, emg_channels, angle_fs_hz,
angle_source, participant_profile, seed).
"""

from __future__ import annotations

import filecmp
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.lib.stride_tricks import sliding_window_view
from sklearn.linear_model import LinearRegression

from server.cli import main
from server.features import FeatureConfig, features_batch
from server.participants import (
    get_profile,
    make_individual,
    simulate_acquisition,
    synthesize_dataset,
)
from server.protocol import Protocol
from server.storage import SessionStore
from server.storage.export import export_session
from server.task import cue_config

# Band-pass below the 100 Hz Nyquist of the 200 Hz Myo (DESIGN §3.1 clamps it anyway).
FEATURES = FeatureConfig(fs_hz=200.0, band_hz=(20.0, 95.0))
STREAMS = ("emg", "angle", "cue")


def _stored(folder: Path) -> dict[str, tuple[np.ndarray, dict[str, np.ndarray]]]:
    store = SessionStore.open(folder)
    return {s: store.read_stream(s) for s in STREAMS}


def _events(folder: Path) -> list[tuple]:
    return [(e.kind, e.t_s, e.payload) for e in SessionStore.open(folder).events()]


def test_same_seed_gives_identical_data_byte_for_byte(
    tmp_path: Path, short_protocol: Protocol
) -> None:
    a, b = tmp_path / "a" / "ds", tmp_path / "b" / "ds"
    a.parent.mkdir()
    b.parent.mkdir()
    synthesize_dataset(a, 11, "able", short_protocol)
    synthesize_dataset(b, 11, "able", short_protocol)
    sa, sb = _stored(a), _stored(b)
    for stream in STREAMS:
        ta, ca = sa[stream]
        tb, cb = sb[stream]
        assert ta.tobytes() == tb.tobytes()
        assert list(ca) == list(cb)
        for col in ca:
            assert ca[col].tobytes() == cb[col].tobytes(), (stream, col)
    assert _events(a) == _events(b)
    assert SessionStore.open(a).meta() == SessionStore.open(b).meta()
    # and the exported files (metadata.json carries the export time, so it is left out)
    export_session(a, "csv", tmp_path / "xa")
    export_session(b, "csv", tmp_path / "xb")
    for name in ("emg.csv", "angle.csv", "cue.csv", "events.csv"):
        assert filecmp.cmp(tmp_path / "xa" / name, tmp_path / "xb" / name, shallow=False), name


def test_different_seeds_differ(tmp_path: Path, short_protocol: Protocol) -> None:
    synthesize_dataset(tmp_path / "s1", 1, "able", short_protocol)
    synthesize_dataset(tmp_path / "s2", 2, "able", short_protocol)
    s1, s2 = _stored(tmp_path / "s1"), _stored(tmp_path / "s2")
    assert not np.array_equal(s1["emg"][1]["ch8"], s2["emg"][1]["ch8"])
    assert not np.array_equal(s1["angle"][1]["q_fe_rad"], s2["angle"][1]["q_fe_rad"])
    # the cue is the protocol's, not the participant's
    np.testing.assert_array_equal(s1["cue"][1]["cue_fe_rad"], s2["cue"][1]["cue_fe_rad"])


@pytest.mark.parametrize("profile", ["able", "amputee"])
def test_stored_format_follows_the_dataset_contract(
    tmp_path: Path, short_protocol: Protocol, profile: str
) -> None:
    out = tmp_path / "ds"
    summary = synthesize_dataset(out, 4, profile, short_protocol)
    store = SessionStore.open(out)
    assert set(store.streams) == set(STREAMS)
    assert store.streams["emg"].names == tuple(f"ch{i}" for i in range(1, 9))
    assert store.streams["angle"].names == ("q_fe_rad", "q_urd_rad")
    assert store.streams["cue"].names == ("cue_fe_rad", "cue_urd_rad")
    meta = store.meta()
    assert meta["emg_fs_hz"] == 200.0 and meta["emg_channels"] == 8
    assert meta["angle_fs_hz"] == 100.0
    assert meta["angle_source"] == ("cue" if profile == "amputee" else "virtual_mocap")
    assert meta["participant_profile"] == profile and meta["seed"] == 4
    t_emg, emg = store.read_stream("emg")
    np.testing.assert_allclose(np.diff(t_emg), 1 / 200.0, rtol=0, atol=1e-9)
    x = np.stack(list(emg.values()), axis=1)
    assert np.array_equal(x, np.rint(x)) and x.min() >= -128 and x.max() <= 127  # int8 counts
    t_ang, _ = store.read_stream("angle")
    np.testing.assert_allclose(np.diff(t_ang), 1 / 100.0, rtol=0, atol=1e-9)
    starts, ends = store.events("rep_start"), store.events("rep_end")
    n = short_protocol.acquisition.fe_repetitions + short_protocol.acquisition.urd_repetitions
    assert [e.payload["index"] for e in starts] == list(range(n))
    assert [e.payload["index"] for e in ends] == list(range(n))
    for s, e in zip(starts, ends, strict=True):
        assert {"index", "axis", "cocontraction", "block"} <= set(s.payload)
        assert s.payload["block"] == "acquisition" and s.payload == e.payload
        assert e.t_s - s.t_s == pytest.approx(short_protocol.acquisition.repetition_s)
    axes = [e.payload["axis"] for e in starts]
    assert axes.count("fe") == summary.n_fe == short_protocol.acquisition.fe_repetitions
    levels = {e.payload["cocontraction"] for e in starts}
    assert levels == {"relaxed", "medium", "stiff"}
    # channels 4 and 8 carry the muscles: they are the strongest
    rms = np.sqrt((x * x).mean(axis=0))
    assert set(np.argsort(rms)[-2:]) == {3, 7}


def test_amputee_angle_stream_is_the_cue(tmp_path: Path, short_protocol: Protocol) -> None:
    synthesize_dataset(tmp_path / "amp", 0, "amputee", short_protocol)
    s = _stored(tmp_path / "amp")
    t_ang, ang = s["angle"]
    t_cue, cue = s["cue"]
    k = np.rint(t_ang * 1000).astype(int)
    np.testing.assert_array_equal(t_cue[k], t_ang)
    np.testing.assert_array_equal(ang["q_fe_rad"], cue["cue_fe_rad"][k])
    np.testing.assert_array_equal(ang["q_urd_rad"], cue["cue_urd_rad"][k])


def _envelope_correlations(profile: str, seed: int, protocol: Protocol) -> tuple[float, float]:
    run = simulate_acquisition(make_individual(get_profile(profile), seed), cue_config(protocol))
    rows, _ = features_batch(run.emg, FEATURES, run.emg_t_s)
    k = np.rint(run.emg_t_s / run.timeline.dt_s).astype(int)
    d = run.drives[k]
    w, step = FEATURES.window_n, FEATURES.step_n
    env = np.sqrt(sliding_window_view(d * d, w, axis=0)[::step].mean(axis=-1))
    return (
        float(np.corrcoef(rows[:, 3], env[:, 0])[0, 1]),  # channel 4: extensor drive
        float(np.corrcoef(rows[:, 7], env[:, 1])[0, 1]),  # channel 8: flexor drive
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_emg_rms_envelope_follows_the_drive(seed: int, short_protocol: Protocol) -> None:
    """Issue 4: correlation > 0.9 between the channel 4/8 RMS (server.features) and the
    RMS of the drive over the same 160 ms windows."""
    c4, c8 = _envelope_correlations("able", seed, short_protocol)
    assert c4 > 0.9 and c8 > 0.9


def _fe_mask(run) -> np.ndarray:  # type: ignore[no-untyped-def]
    m = np.zeros(run.t_s.size, bool)
    for s in run.timeline.spans:
        if s.rep.axis == "fe":
            m[s.k_start : s.k_end] = True
    return m


@pytest.mark.parametrize("seed", [0, 5])
def test_measured_angle_follows_the_cue(seed: int, short_protocol: Protocol) -> None:
    """Lag-compensated: the best lag lies in 120-320 ms (intent lag 90-200 ms plus the
    wrist's ~50 ms), correlation > 0.97 and RMSE < 4 deg at that lag (the intent's own
    per-repetition gain sd 6 % of 40 deg ~ 2.4 deg, drift 1 deg, tracking and mocap error)."""
    ind = make_individual(get_profile("able"), seed)
    run = simulate_acquisition(ind, cue_config(short_protocol))
    ang_k = np.rint(run.angle_t_s / run.timeline.dt_s).astype(int)
    cue = run.cue_fe_rad[ang_k]
    meas = run.angle[:, 0]
    m = _fe_mask(run)[ang_k]
    idx = np.nonzero(m)[0]
    best = max(range(0, 41), key=lambda lag: np.corrcoef(cue[idx], meas[idx + lag])[0, 1])
    lag_s = best / ind.mocap_fs_hz
    corr = np.corrcoef(cue[idx], meas[idx + best])[0, 1]
    rmse = math.degrees(float(np.sqrt(np.mean((meas[idx + best] - cue[idx]) ** 2))))
    assert 0.12 <= lag_s <= 0.32
    assert corr > 0.97
    assert rmse < 4.0


def test_deviation_leaks_into_flexion_extension(short_protocol: Protocol) -> None:
    """The mocap's FE reading minus the true FE is urd_leak times the deviation (+ noise)."""
    ind = make_individual(get_profile("able"), 3)
    run = simulate_acquisition(ind, cue_config(short_protocol))
    k = np.rint(run.angle_t_s / run.timeline.dt_s).astype(int)
    err_fe = run.angle[:, 0] - run.q_fe_rad[k]
    slope = np.polyfit(run.q_urd_rad[k], err_fe, 1)[0]
    # slope sd ~ noise / (sd(urd) sqrt(n)) ~ 0.007 rad / (0.1 rad * 60) ~ 1e-3
    assert slope == pytest.approx(ind.urd_leak, abs=5e-3)
    assert 0.03 <= slope <= 0.05 + 5e-3


def _decodability(profile: str, seed: int, protocol: Protocol) -> float:
    """Cross-validated (leave one repetition out) R² of a linear map from the log RMS of
    the 8 channels to the cue on the FE repetitions."""
    run = simulate_acquisition(make_individual(get_profile(profile), seed), cue_config(protocol))
    rows, t = features_batch(run.emg, FEATURES, run.emg_t_s)
    k = np.rint(t / run.timeline.dt_s).astype(int)
    cue = run.cue_fe_rad[np.clip(k - 150, 0, None)]  # the participant lags the cue
    rep = np.full(t.size, -1)
    for i, s in enumerate(run.timeline.spans):
        if s.rep.axis == "fe":
            rep[(k >= s.k_start) & (k < s.k_end)] = i
    use = rep >= 0
    X, y, g = np.log(rows[use]), cue[use], rep[use]
    r2 = []
    for gi in np.unique(g):
        fit = LinearRegression().fit(X[g != gi], y[g != gi])
        res = y[g == gi] - fit.predict(X[g == gi])
        r2.append(1.0 - res.var() / y[g == gi].var())
    return float(np.mean(r2))


def test_amputee_profile_is_measurably_noisier(short_protocol: Protocol) -> None:
    """Over seeds 0-2: the amputee's channel 4/8 envelopes follow its own drives less
    closely (more signal-dependent EMG noise; mean correlation lower by > 0.01, measured
    0.945 vs 0.964) and its EMG predicts the cue less well (R² 0.824 vs 0.835). The
    armband's noise floor is the same for both (see the rest-RMS test below)."""
    seeds = (0, 1, 2)
    env = {p: np.mean([_envelope_correlations(p, s, short_protocol) for s in seeds])
           for p in ("able", "amputee")}  # fmt: skip
    r2 = {p: np.mean([_decodability(p, s, short_protocol) for s in seeds])
          for p in ("able", "amputee")}  # fmt: skip
    assert env["amputee"] < env["able"] - 0.01
    assert r2["amputee"] < r2["able"] - 0.005
    assert env["amputee"] > 0.7  # noisier, but still EMG of the drives


# Raw RMS per channel of the real Myo rest recordings (LibEMG 2.0.3 test data, the rest
# class, 4 repetitions x 8 channels; docs/participants.md §4): 1.2 .. 3.0 counts.
MYO_REST_RMS_COUNTS = (1.2, 3.0)


@pytest.mark.parametrize("profile", ["able", "amputee"])
def test_rest_emg_is_as_quiet_as_a_real_myo_at_rest(profile: str, paper: Protocol) -> None:
    """Between repetitions (the paper's 4 s rest, away from the co-contraction ramps) every
    channel's raw RMS lies in the range of real Myo rest recordings: the amputee wears the
    same armband, so its floor is no higher than the hardware's."""
    acq = paper.acquisition.model_copy(update={"fe_repetitions": 2, "urd_repetitions": 1})
    protocol = paper.model_copy(update={"acquisition": acq})
    lo, hi = MYO_REST_RMS_COUNTS
    for seed in (0, 1):
        run = simulate_acquisition(
            make_individual(get_profile(profile), seed), cue_config(protocol)
        )
        dt, spans = run.timeline.dt_s, run.timeline.spans
        rest = np.zeros(run.emg_t_s.size, bool)
        for a, b in itertools.pairwise(spans):
            # 1.5 s after a repetition (lagged end, relaxation), 1.2 s before the next one
            # (the instruction is adopted 1 s ahead).
            rest |= (run.emg_t_s >= a.k_end * dt + 1.5) & (run.emg_t_s < b.k_start * dt - 1.2)
        assert rest.sum() > 200
        x = run.emg[rest]
        rms = np.sqrt(np.mean((x - x.mean(axis=0)) ** 2, axis=0))
        assert np.all((rms >= lo) & (rms <= hi)), (profile, seed, rms)


def test_cli_synth_writes_and_summarises(
    tmp_path: Path, short_protocol_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cli"
    argv = ["dataset", "synth", "--out", str(out), "--seed", "2", "--protocol",
            str(short_protocol_file)]  # fmt: skip
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "2 flexion-extension + 2 ulnar-radial deviation" in text
    assert SessionStore.open(out).meta()["seed"] == 2
    assert main(argv) == 2  # exists already
    assert "already exists" in capsys.readouterr().err
    bad = ["dataset", "synth", "--out", str(tmp_path / "x"), "--seed", "1"]
    assert main([*bad, "--profile", "nobody", "--protocol", str(short_protocol_file)]) == 2
    assert "--profile" in capsys.readouterr().err
    assert main([*bad, "--protocol", str(tmp_path / "missing.toml")]) == 2
    assert "--protocol" in capsys.readouterr().err
    assert main(["dataset", "synth", "--out", str(tmp_path / "y"), "--seed", "-3"]) == 2


def test_cli_synth_overrides_the_repetitions_as_for_the_papers_amputee(
    tmp_path: Path, short_protocol_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--urd-repetitions 0 is the paper's amputee acquisition (flexion-extension only);
    the loader then sees flexion-extension trials only. Bad counts name the option."""
    import warnings

    from server.training import load_dataset

    out = tmp_path / "fe"
    base = ["dataset", "synth", "--seed", "2", "--profile", "amputee", "--protocol",
            str(short_protocol_file)]  # fmt: skip
    assert main([*base, "--out", str(out), "--urd-repetitions", "0"]) == 0
    assert "2 flexion-extension + 0 ulnar-radial deviation" in capsys.readouterr().out
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the 20-500 Hz band clamped below Nyquist
        ds = load_dataset(out)
    assert [t.axis for t in ds.trials] == ["fe", "fe"]
    assert main([*base, "--out", str(tmp_path / "a"), "--urd-repetitions", "-1"]) == 2
    assert "--urd-repetitions" in capsys.readouterr().err
    both = ["--fe-repetitions", "0", "--urd-repetitions", "0"]
    assert main([*base, "--out", str(tmp_path / "b"), *both]) == 2
    assert "at least one repetition" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_the_training_loader_reads_the_dataset_and_its_export(
    tmp_path: Path, short_protocol: Protocol
) -> None:
    """The contract's consumer (server.training.load_dataset) reads the session folder and
    its csv export alike: same trials, same data hash."""
    import warnings

    from server.training import load_dataset

    out = tmp_path / "ds"
    synthesize_dataset(out, 8, "able", short_protocol)
    export_session(out, "csv", tmp_path / "x")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the 20-500 Hz band clamped below Nyquist
        a = load_dataset(out)
        b = load_dataset(tmp_path / "x")
    assert len(a.trials) == 6 and a.angle_source == "virtual_mocap"
    assert [t.axis for t in a.trials] == ["fe"] * 3 + ["urd"] * 3
    assert a.sha256 == b.sha256
