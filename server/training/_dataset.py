"""One loader for training data: a session folder or its csv/parquet export.

``load_dataset(path)`` validates the structure first (streams, channels, events,
every trial holding EMG and angle samples) and only then computes the features
(DESIGN §3.1: band-pass, at 200 Hz clamped below Nyquist; rectify; RMS 160 ms /
40 ms), the reference angle at the feature instants, the seeded split by trial and
the normaliser (per-channel maximum over the training trials). The dataset hash is
taken over the canonical arrays, so a session and its exports hash the same.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from server.features import (
    BandClampWarning,
    FeatureConfig,
    Normalizer,
    design_bandpass,
    features_batch,
)
from server.protocol import Channels

from ._errors import DatasetError
from ._sources import RawRecording, read_recording
from ._split import Split, split_trials
from ._trials import TrialSpan, pair_trials

N_CHANNELS_MIN = 8  # the armband's channels (the protocol's map picks M's and B's)
ANGLE_COLUMN = "q_fe_rad"
HASH_VERSION = b"impedance-lab training dataset v1\n"
Which = Literal["train", "validation", "all"]


@dataclass(frozen=True, slots=True)
class TrialRows:
    """Concatenated feature rows of some trials: normalised features ``e`` (m, c), the
    reference angle ``q_rad`` (m,), row offsets ``trial_start`` (n + 1,) and the trials'
    positions in the dataset."""

    e: np.ndarray
    q_rad: np.ndarray
    trial_start: np.ndarray
    positions: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class TrainingDataset:
    """A loaded training dataset (arrays float64; times [s] on the session clock).

    ``features`` (k, c) raw RMS rows stamped ``feature_t_s`` (k,) (the window's last
    sample); ``q_target_rad`` (k,) the measured flexion angle at the end of each row's
    hold (``feature_t_s + step``), where the framework's output for that row is
    compared; ``trial_rows[i]`` = (first row, end row) of trial i.
    """

    path: str
    source: str
    sha256: str
    channel_names: tuple[str, ...]
    emg_fs_hz: float
    emg_t_s: np.ndarray
    emg: np.ndarray
    angle_t_s: np.ndarray
    angle_fe_rad: np.ndarray
    angle_source: str
    feature_config: FeatureConfig
    band: dict[str, Any] | None
    feature_t_s: np.ndarray
    features: np.ndarray
    q_target_rad: np.ndarray
    trials: tuple[TrialSpan, ...]
    trial_rows: tuple[tuple[int, int], ...]
    split: Split
    normalizer: Normalizer
    channels: Channels  # the protocol's channel map (1-based), see load_dataset
    channels_source: str  # where it came from: "protocol of the session", "argument", "default"

    @property
    def n_channels(self) -> int:
        return len(self.channel_names)

    @property
    def mtu_columns(self) -> tuple[int, int]:
        """0-based feature columns of (extensor, flexor): method M's inputs."""
        return (self.channels.extensor - 1, self.channels.flexor - 1)

    @property
    def baseline_columns(self) -> tuple[int, ...]:
        """0-based feature columns of method B's inputs (``channels.baseline``)."""
        return tuple(c - 1 for c in self.channels.baseline)

    def positions(self, which: Which | Sequence[int]) -> tuple[int, ...]:
        if which == "train":
            return self.split.train
        if which == "validation":
            return self.split.validation
        if which == "all":
            return tuple(range(len(self.trials)))
        return tuple(int(i) for i in which)  # type: ignore[union-attr]

    def rows(
        self, which: Which | Sequence[int] = "train", normalizer: Normalizer | None = None
    ) -> TrialRows:
        """Normalised features (by ``normalizer``, default the dataset's own) and the
        reference of the chosen trials, concatenated."""
        pos = self.positions(which)
        sl = [slice(*self.trial_rows[i]) for i in pos]
        norm = normalizer or self.normalizer
        e = norm.apply(np.vstack([self.features[s] for s in sl]))
        q = np.concatenate([self.q_target_rad[s] for s in sl])
        starts = np.cumsum([0] + [s.stop - s.start for s in sl]).astype(np.int64)
        return TrialRows(np.ascontiguousarray(e), np.ascontiguousarray(q), starts, pos)

    def trivial_prediction_rad(self) -> float:
        """The trivial predictor: the mean reference angle over the training trials."""
        return float(np.mean(self.rows("train").q_rad))

    def describe(self) -> dict[str, Any]:
        """JSON-able summary recorded with every model."""
        return {
            "path": self.path,
            "source": self.source,
            "sha256": self.sha256,
            "angle_source": self.angle_source,
            "emg_fs_hz": self.emg_fs_hz,
            "channels": list(self.channel_names),
            "channel_map": {**self.channels.model_dump(mode="json"), "from": self.channels_source},
            "features": {**self.feature_config.model_dump(mode="json"), "band": self.band},
            "reference": f"{ANGLE_COLUMN} linearly interpolated at feature time + step",
            "n_trials": len(self.trials),
            "trials": [t.to_dict() for t in self.trials],
            "split": self.split.to_dict(self.trials),
            "normalizer": self.normalizer.model_dump(mode="json"),
        }


def load_dataset(
    path: str | Path,
    *,
    train_fraction: float = 0.6,
    split_seed: int = 0,
    feature_config: FeatureConfig | None = None,
    channels: Channels | None = None,
) -> TrainingDataset:
    """Load, validate and prepare a training dataset (see the module docstring).

    ``channels``: the channel map M and B train on; None: the ``[channels]`` of the
    protocol the session recorded (a session folder, or an export's ``protocol``
    table), else (a dataset without protocol) the protocol's default map. Recorded in
    ``describe()`` with where it came from.
    """
    raw = read_recording(path)
    names, emg_t, emg, fs = _emg(raw)
    channels, channels_source = _channel_map(raw, channels, len(names))
    angle_t, angle = _angle(raw)
    trials = pair_trials(raw.events)
    _check_trials(trials, emg_t, angle_t)
    split = split_trials(trials, train_fraction, split_seed)  # cheap; fails before features
    cfg = feature_config or FeatureConfig(fs_hz=fs)
    if abs(cfg.fs_hz - fs) > 1e-9 * fs:
        raise DatasetError(f"feature_config.fs_hz = {cfg.fs_hz} but the EMG is at {fs} Hz")
    band = None
    design = None
    if cfg.band_hz is not None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BandClampWarning)  # recorded in ``band`` instead
            design = design_bandpass(cfg.fs_hz, cfg.band_hz, cfg.filter_order)
        band = design.describe()
    rows, ft = features_batch(emg, cfg, emg_t, design=design)
    q_target = np.interp(ft + cfg.effective_step_s, angle_t, angle)
    trial_rows = _trial_rows(trials, ft, cfg.effective_step_s)
    train = np.vstack([rows[slice(*trial_rows[i])] for i in split.train])
    try:
        normalizer = Normalizer.fit(train, channel_names=names)
    except ValueError as exc:
        raise DatasetError(f"{raw.path}: {exc}") from None
    return TrainingDataset(
        path=str(raw.path),
        source=raw.source,
        sha256=dataset_hash(names, emg_t, emg, angle_t, angle, trials),
        channel_names=names,
        emg_fs_hz=fs,
        emg_t_s=emg_t,
        emg=emg,
        angle_t_s=angle_t,
        angle_fe_rad=angle,
        angle_source=str(raw.meta.get("angle_source", "unknown")),
        feature_config=cfg,
        band=band,
        feature_t_s=ft,
        features=rows,
        q_target_rad=q_target,
        trials=trials,
        trial_rows=trial_rows,
        split=split,
        normalizer=normalizer,
        channels=channels,
        channels_source=channels_source,
    )


def _channel_map(
    raw: RawRecording, channels: Channels | None, n_channels: int
) -> tuple[Channels, str]:
    source = "argument"
    if channels is None:
        recorded = (raw.protocol or {}).get("channels")
        source = "protocol of the session" if recorded is not None else "default"
        try:
            channels = Channels() if recorded is None else Channels.model_validate(recorded)
        except ValueError as exc:
            raise DatasetError(f"{raw.path}: the session's protocol: channels: {exc}") from None
    used = {"extensor": channels.extensor, "flexor": channels.flexor}
    used |= {f"baseline[{i}]": c for i, c in enumerate(channels.baseline)}
    for name, c in used.items():
        if c > n_channels:
            raise DatasetError(
                f"{raw.path}: channels.{name} = {c}, but the EMG has {n_channels} channels"
            )
    return channels, source


def _clean(a: np.ndarray) -> np.ndarray:
    # + 0.0 maps -0.0 to 0.0: a CSV export writes "-0" and reads back an integer 0.
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64) + 0.0)


def _emg(raw: RawRecording) -> tuple[tuple[str, ...], np.ndarray, np.ndarray, float]:
    if "emg" not in raw.streams:
        raise DatasetError(f"{raw.path}: no 'emg' stream")
    t, cols = raw.streams["emg"]
    n = int(raw.meta.get("emg_channels", N_CHANNELS_MIN))
    n = max(n, N_CHANNELS_MIN)
    names = tuple(f"ch{i + 1}" for i in range(n))
    alt = tuple(f"emg_{i}" for i in range(n))  # the runtime's default EMG schema
    if all(a in cols for a in alt) and not any(c in cols for c in names):
        cols = {c: cols[a] for c, a in zip(names, alt, strict=True)}
    missing = [c for c in names if c not in cols]
    if missing:
        raise DatasetError(
            f"{raw.path}: emg stream is missing channel(s) {', '.join(missing)} "
            f"(needs {names[0]}..{names[-1]}; has {', '.join(sorted(cols)) or 'none'})"
        )
    if t.shape[0] < 2:
        raise DatasetError(f"{raw.path}: the emg stream holds {t.shape[0]} samples")
    x = np.column_stack([_clean(cols[c]) for c in names])
    t = _clean(t)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(t))):
        raise DatasetError(f"{raw.path}: the emg stream contains non-finite values")
    if np.any(np.diff(t) <= 0):
        raise DatasetError(f"{raw.path}: emg timestamps must increase")
    fs = raw.meta.get("emg_fs_hz")
    fs = float(fs) if isinstance(fs, int | float) and fs > 0 else float(1.0 / np.median(np.diff(t)))
    return names, t, x, fs


def _angle(raw: RawRecording) -> tuple[np.ndarray, np.ndarray]:
    if "angle" in raw.streams:
        t, cols = raw.streams["angle"]
        if ANGLE_COLUMN not in cols:
            raise DatasetError(f"{raw.path}: angle stream has no column {ANGLE_COLUMN!r}")
        q = cols[ANGLE_COLUMN]
    elif "cue" in raw.streams and "q_meas_fe_rad" in raw.streams["cue"][1]:
        # The runtime's acquisition stores the measured angle in its cue stream.
        t, cols = raw.streams["cue"]
        q = cols["q_meas_fe_rad"]
        if not np.any(np.isfinite(q)) and "cue_fe_rad" in cols:
            q = cols["cue_fe_rad"]  # an amputee: the reference is the cue
    else:
        raise DatasetError(f"{raw.path}: no 'angle' stream (the measured wrist angle)")
    t, q = _clean(t), _clean(q)
    if t.shape[0] < 2:
        raise DatasetError(f"{raw.path}: the angle stream holds {t.shape[0]} samples")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(t))):
        raise DatasetError(f"{raw.path}: the angle stream contains non-finite values")
    if np.any(np.diff(t) <= 0):
        raise DatasetError(f"{raw.path}: angle timestamps must increase")
    return t, q


def _count(t: np.ndarray, t0: float, t1: float) -> int:
    return int(np.searchsorted(t, t1, "right") - np.searchsorted(t, t0, "left"))


def _check_trials(trials: Sequence[TrialSpan], emg_t: np.ndarray, angle_t: np.ndarray) -> None:
    for tr in trials:
        where = f"trial {tr.index} ({tr.axis}, t = {tr.t_start_s:g}..{tr.t_end_s:g} s)"
        if not tr.t_end_s > tr.t_start_s:
            raise DatasetError(f"{where}: empty trial (rep_end is not after rep_start)")
        if _count(emg_t, tr.t_start_s, tr.t_end_s) == 0:
            raise DatasetError(f"{where}: empty trial, no EMG sample in its span")
        if _count(angle_t, tr.t_start_s, tr.t_end_s) < 2:
            raise DatasetError(f"{where}: empty trial, fewer than 2 angle samples in its span")


def _trial_rows(
    trials: Sequence[TrialSpan], ft: np.ndarray, step_s: float
) -> tuple[tuple[int, int], ...]:
    """Rows whose window ends inside the trial and whose hold ends by its end."""
    out = []
    eps = 1e-9
    for tr in trials:
        r0 = int(np.searchsorted(ft, tr.t_start_s - eps, "left"))
        r1 = int(np.searchsorted(ft, tr.t_end_s - step_s + eps, "right"))
        if r1 <= r0:
            raise DatasetError(
                f"trial {tr.index} (t = {tr.t_start_s:g}..{tr.t_end_s:g} s): empty trial, "
                "shorter than one feature step"
            )
        out.append((r0, r1))
    return tuple(out)


def dataset_hash(
    names: Sequence[str],
    emg_t: np.ndarray,
    emg: np.ndarray,
    angle_t: np.ndarray,
    angle: np.ndarray,
    trials: Sequence[TrialSpan],
) -> str:
    """SHA-256 of the canonical content (little-endian float64 arrays + trials as JSON)."""
    h = hashlib.sha256(HASH_VERSION)
    h.update(json.dumps(list(names)).encode())
    for a in (emg_t, emg, angle_t, angle):
        h.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
    h.update(json.dumps([t.to_dict() for t in trials], sort_keys=True).encode())
    return h.hexdigest()
