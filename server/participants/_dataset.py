"""A synthetic training dataset stored exactly as a recorded acquisition block.

Layout (the dataset contract shared with the runtime and server.training): a
session folder (``SessionStore``) with streams

- ``emg``: raw EMG at the EMG rate, columns ``ch1`` .. ``ch8`` (ADC counts);
- ``angle``: ``q_fe_rad`` (+ = flexion), ``q_urd_rad`` at the mocap rate: the
  virtual motion capture, or the cue for a profile with ``angle_source = "cue"``;
- ``cue``: ``cue_fe_rad``, ``cue_urd_rad`` at the loop rate (1 kHz);

events ``acquisition_start``, ``rep_start`` / ``rep_end`` (payload ``index``
(0-based), ``axis``, ``cocontraction``, ``block = "acquisition"``, and the
``attempt`` number), ``acquisition_end``; meta ``emg_fs_hz``, ``emg_channels``
(the channel count), ``angle_fs_hz``, ``angle_source``, ``participant_profile``,
``seed``, plus ``virtual_participant`` (every realised parameter: the ground
truth) and ``synthetic = true``. Wall-clock stamps are a fixed
``SYNTHETIC_UTC`` so that the same seed gives the same stored values.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from server.protocol import Protocol, load_protocol
from server.storage import ColumnSpec, SessionStore, SourceSettings, StreamSchema
from server.task import AcquisitionEnd, AcquisitionStart, RepEnd, RepStart, TaskEvent, cue_config

from ._acquisition import AcquisitionRun, simulate_acquisition
from ._individual import Individual, make_individual, with_electrodes
from ._profile import ParticipantProfile
from ._profiles import get_profile

SYNTHETIC_UTC = "2000-01-01T00:00:00.000000+00:00"
BLOCK = "acquisition"
CHUNK_ROWS = 20_000
_SESSION_ID_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}")


def emg_channel_names(n_channels: int) -> tuple[str, ...]:
    """``ch1`` .. ``chN`` (1-based, as on the armband)."""
    return tuple(f"ch{i + 1}" for i in range(n_channels))


def dataset_streams(
    n_channels: int, emg_fs_hz: float, angle_fs_hz: float, cue_fs_hz: float
) -> list[StreamSchema]:
    """The three stream schemas of a training dataset."""
    emg = StreamSchema(
        "emg",
        tuple(ColumnSpec(n, "a.u.", f"raw EMG {n}") for n in emg_channel_names(n_channels)),
        emg_fs_hz,
        "raw EMG samples (virtual participant through the synthetic EMG model)",
        "emg",
    )
    angle = StreamSchema(
        "angle",
        (
            ColumnSpec("q_fe_rad", "rad", "wrist flexion-extension angle, + = flexion"),
            ColumnSpec("q_urd_rad", "rad", "wrist ulnar-radial deviation angle, + = ulnar"),
        ),
        angle_fs_hz,
        "training reference angle (see meta angle_source)",
        "misc",
    )
    cue = StreamSchema(
        "cue",
        (
            ColumnSpec("cue_fe_rad", "rad", "cue on the flexion-extension axis"),
            ColumnSpec("cue_urd_rad", "rad", "cue on the ulnar-radial deviation axis"),
        ),
        cue_fs_hz,
        "visual cue of the training-data acquisition, at the loop rate",
        "misc",
    )
    return [emg, angle, cue]


def event_records(
    events: Sequence[TaskEvent], run: AcquisitionRun
) -> list[tuple[str, float, dict]]:
    """(kind, t_s, payload) of the stored events, in order."""
    reps = {s.rep.index: s.rep for s in run.timeline.spans}
    out: list[tuple[str, float, dict]] = []
    for ev in events:
        if isinstance(ev, RepStart | RepEnd):
            rep = reps[ev.rep_index]
            payload = {
                "index": rep.index,
                "axis": rep.axis,
                "cocontraction": rep.cocontraction,
                "block": BLOCK,
                "attempt": ev.attempt,
            }
            out.append((ev.kind, ev.t_s, payload))
        elif isinstance(ev, AcquisitionStart):
            out.append((ev.kind, ev.t_s, {"block": BLOCK, "of_total": ev.of_total}))
        elif isinstance(ev, AcquisitionEnd):
            out.append((ev.kind, ev.t_s, {"block": BLOCK, "attempts": ev.attempts}))
    return out


def dataset_meta(run: AcquisitionRun, ind: Individual, cue_fs_hz: float) -> dict[str, Any]:
    return {
        "emg_fs_hz": float(ind.emg.fs_hz),
        "emg_channels": int(ind.emg.n_channels),
        "angle_fs_hz": float(ind.mocap_fs_hz),
        "angle_source": run.angle_source,
        "participant_profile": ind.profile,
        "seed": ind.seed,
        "synthetic": True,
        "cue_fs_hz": float(cue_fs_hz),
        "emg_channel_names": list(emg_channel_names(ind.emg.n_channels)),
        "virtual_participant": ind.describe(),
        "follow": {
            "lags_s": list(run.plan.lags_s),
            "gains": list(run.plan.gains),
            "cocontraction_levels": list(run.plan.levels),
        },
    }


def _append(writer: Any, stream: str, t: np.ndarray, cols: dict[str, np.ndarray]) -> None:
    for i in range(0, t.shape[0], CHUNK_ROWS):
        sl = slice(i, i + CHUNK_ROWS)
        writer.append_samples(stream, t[sl], {k: v[sl] for k, v in cols.items()})


def write_dataset(
    run: AcquisitionRun,
    ind: Individual,
    out: Path | str,
    *,
    protocol: Protocol | None = None,
    session_id: str | None = None,
) -> SessionStore:
    """Store ``run`` as a new session folder ``out`` (which must not exist)."""
    out = Path(out)
    if session_id is None:
        session_id = out.name if _SESSION_ID_RE.fullmatch(out.name) else "synthetic"
    cue_fs = 1.0 / run.timeline.dt_s
    n_ch = run.emg.shape[1]
    store = SessionStore.create(
        out,
        session_id,
        f"virtual{ind.profile.replace('_', '')}{ind.seed}"[:32],
        streams=dataset_streams(n_ch, ind.emg.fs_hz, ind.mocap_fs_hz, cue_fs),
        meta=dataset_meta(run, ind, cue_fs),
        created_utc=SYNTHETIC_UTC,
    )
    writer = store.writer(wall_clock=lambda: SYNTHETIC_UTC)
    try:
        if protocol is not None:
            writer.set_protocol(protocol.resolved())
        settings = {
            "profile": ind.profile,
            "seed": ind.seed,
            "emg": ind.emg.model_dump(mode="json"),
        }
        writer.set_source(SourceSettings("virtual", settings, 0.0))
        names = emg_channel_names(n_ch)
        _append(writer, "emg", run.emg_t_s, {n: run.emg[:, i] for i, n in enumerate(names)})
        _append(
            writer,
            "angle",
            run.angle_t_s,
            {"q_fe_rad": run.angle[:, 0], "q_urd_rad": run.angle[:, 1]},
        )
        _append(
            writer, "cue", run.t_s, {"cue_fe_rad": run.cue_fe_rad, "cue_urd_rad": run.cue_urd_rad}
        )
        for kind, t_s, payload in event_records(run.timeline.events, run):
            writer.append_event(kind, t_s, payload=payload)
        writer.flush()
    finally:
        writer.close()
    if writer.failure is not None:
        raise OSError(f"{out}: writing the dataset failed: {writer.failure}")
    return store


@dataclass(frozen=True, slots=True)
class DatasetSummary:
    """What ``synthesize_dataset`` wrote (for the CLI's summary and tests)."""

    folder: Path
    profile: str
    seed: int
    duration_s: float
    n_fe: int
    n_urd: int
    rows: dict[str, int]
    angle_source: str
    emg_rms_by_level: dict[str, tuple[float, float]]  # level -> (extensor, flexor) RMS [counts]
    fe_range_deg: tuple[float, float]
    mean_lag_s: float


def summarize(run: AcquisitionRun, ind: Individual, folder: Path) -> DatasetSummary:
    spans = run.timeline.spans
    rms: dict[str, list[np.ndarray]] = {}
    fs = ind.emg.fs_hz
    for s in spans:
        t0, t1 = s.k_start * run.timeline.dt_s, s.k_end * run.timeline.dt_s
        j = slice(int(np.ceil(t0 * fs)), int(np.floor(t1 * fs)))
        x = run.emg[j][:, list(ind.emg.source_channels)]
        rms.setdefault(s.rep.cocontraction, []).append(np.sqrt(np.mean(x * x, axis=0)))
    by_level = {k: tuple(float(x) for x in np.mean(v, axis=0)) for k, v in rms.items()}
    deg = np.degrees(run.angle[:, 0])
    return DatasetSummary(
        folder=folder,
        profile=ind.profile,
        seed=ind.seed,
        duration_s=float(run.t_s[-1]),
        n_fe=sum(1 for s in spans if s.rep.axis == "fe"),
        n_urd=sum(1 for s in spans if s.rep.axis == "urd"),
        rows={"emg": run.emg.shape[0], "angle": run.angle.shape[0], "cue": run.t_s.shape[0]},
        angle_source=run.angle_source,
        emg_rms_by_level=by_level,  # type: ignore[arg-type]
        fe_range_deg=(float(deg.min()), float(deg.max())),
        mean_lag_s=float(np.mean(run.plan.lags_s)) if run.plan.lags_s else 0.0,
    )


def synthesize_dataset(
    out: Path | str,
    seed: int,
    profile: str | ParticipantProfile = "able",
    protocol: Protocol | Path | str = "protocols/paper.toml",
    *,
    dt_s: float = 0.001,
) -> DatasetSummary:
    """Draw participant ``seed`` of ``profile``, let it perform the acquisition of
    ``protocol`` and store the result as the session folder ``out`` (must not exist).

    The electrodes over the extensor and the flexor sit on the protocol's
    ``[channels]`` (the armband is put on as the protocol says), so the stored EMG and
    the protocol stored with it agree on the channel map."""
    prof = get_profile(profile) if isinstance(profile, str) else profile
    proto = protocol if isinstance(protocol, Protocol) else load_protocol(protocol)
    out = Path(out)
    if out.exists():
        raise FileExistsError(f"--out {out}: already exists; choose a new folder")
    out.parent.mkdir(parents=True, exist_ok=True)
    ch = proto.channels
    ind = with_electrodes(make_individual(prof, seed), ch.extensor - 1, ch.flexor - 1)
    run = simulate_acquisition(ind, cue_config(proto), dt_s=dt_s)
    write_dataset(run, ind, out, protocol=proto)
    return summarize(run, ind, out)
