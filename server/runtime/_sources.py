"""Building the EMG source a clinician selects (``select_source{kind, settings}``).

``make_source(kind, settings, clock_fn, data_dir)`` is the default factory; the
engine accepts another (``source_factory``) so the virtual participant or tests can
plug in. Sources that generate samples in time get the engine's clock, so their
timestamps are on the loop's time base. Replay files must lie under the data root's
``recordings/`` folder (no path from a browser may leave the data root).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from server.acquisition import (
    EmgSource,
    KeyboardMouseSource,
    LslSource,
    ReplaySource,
    SyntheticSource,
    load_emg_csv,
    read_emg_xdf,
)
from server.runtime._source_settings import (
    KeyboardSettings,
    LslSettings,
    MyoSettings,
    ReplaySettings,
    SourceSettingsError,
    SyntheticSettings,
    VirtualSettings,
    validate_source_settings,
)

SourceFactory = Callable[[str, dict[str, Any], Callable[[], float], Path], EmgSource]


def _alternating_drives(period_s: float, level: float) -> Callable[[np.ndarray], np.ndarray]:
    """Slow alternating flexion/extension drives (extensor, flexor) for a synthetic demo."""

    def drives(t_s: np.ndarray) -> np.ndarray:
        phase = np.sin(2.0 * math.pi * np.asarray(t_s) / period_s)
        ext = 0.05 + level * np.clip(-phase, 0.0, None)
        flex = 0.05 + level * np.clip(phase, 0.0, None)
        return np.stack([ext, flex], axis=-1)

    drives.__name__ = f"alternating_{period_s:g}s"
    return drives


def make_source(
    kind: str, settings: dict[str, Any], clock_fn: Callable[[], float], data_dir: Path
) -> EmgSource:
    """A (not yet started) source of ``kind`` configured from ``settings``, every one of
    them checked first (``_source_settings``; SourceSettingsError names the field)."""
    cfg = validate_source_settings(kind, settings)
    source: EmgSource
    if isinstance(cfg, KeyboardSettings):
        source = KeyboardMouseSource(cfg.config, seed=cfg.seed, clock=clock_fn)
    elif isinstance(cfg, SyntheticSettings):
        source = SyntheticSource(
            cfg.config,
            _alternating_drives(cfg.period_s, cfg.level),
            seed=cfg.seed,
            clock=clock_fn,
            loop=True,
        )
    elif isinstance(cfg, LslSettings):
        source = LslSource(
            name=cfg.name,
            stream_type=cfg.stream_type,
            source_id=cfg.source_id,
            resolve_timeout_s=cfg.resolve_timeout_s,
            clock=clock_fn,
        )
    elif isinstance(cfg, ReplaySettings):
        source = ReplaySource(
            _recording(cfg, data_dir), realtime=cfg.realtime, loop=cfg.loop, clock=clock_fn
        )
    elif isinstance(cfg, MyoSettings):
        from server.acquisition import MyoSource

        source = MyoSource(tty=cfg.tty, clock=clock_fn)
    elif isinstance(cfg, VirtualSettings):
        source = _virtual_participant(cfg, clock_fn)
    else:  # pragma: no cover (validate_source_settings knows every kind)
        raise SourceSettingsError(f"kind: unknown source kind {kind!r}")
    return source


def _recording(cfg: ReplaySettings, data_dir: Path) -> Any:
    base = (data_dir / "recordings").resolve()
    path = (base / cfg.file).resolve()
    if base not in path.parents:
        # Name the folder relative to the data root: a browser never learns server paths.
        raise SourceSettingsError(f"settings.file: {cfg.file!r} is not under recordings/")
    if path.suffix.lower() == ".xdf":
        return read_emg_xdf(path)
    return load_emg_csv(path, fs_hz=cfg.fs_hz)


def _virtual_participant(cfg: VirtualSettings, clock_fn: Callable[[], float]) -> EmgSource:
    """The virtual participant of ``server.participants`` (issue 4), when it exists."""
    try:
        from server.participants import make_virtual_source
    except ImportError as exc:
        raise SourceSettingsError(
            "kind 'virtual': server.participants.make_virtual_source is not available"
        ) from exc
    return make_virtual_source(cfg.model_dump(), clock=clock_fn)
