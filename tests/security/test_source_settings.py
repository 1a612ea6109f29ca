"""EMG source settings (issue 13 item 11): every setting of every source kind is bounded
and finite, and a bad one is refused with an error that names the field.

``select_source synthetic {"period_s": 0}`` used to be accepted and turned the EMG into
NaN (a sine of t / 0)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from server.runtime._sources import SourceSettingsError, make_source

NAN, INF = math.nan, math.inf

BAD: list[tuple[str, dict[str, Any], str]] = [
    # kind, settings, the field the error must name
    ("synthetic", {"period_s": 0}, "settings.period_s"),
    ("synthetic", {"period_s": -3.0}, "settings.period_s"),
    ("synthetic", {"period_s": NAN}, "settings.period_s"),
    ("synthetic", {"period_s": INF}, "settings.period_s"),
    ("synthetic", {"period_s": "soon"}, "settings.period_s"),
    ("synthetic", {"level": NAN}, "settings.level"),
    ("synthetic", {"level": 50.0}, "settings.level"),
    ("synthetic", {"seed": -1}, "settings.seed"),
    ("synthetic", {"seed": 1.5}, "settings.seed"),
    ("synthetic", {"config": {"fs_hz": 1e12}}, "settings.config.fs_hz"),
    ("synthetic", {"config": {"gain": 1e300}}, "settings.config.gain"),
    ("synthetic", {"config": {"noise_floor": INF}}, "settings.config.noise_floor"),
    ("synthetic", {"config": {"crosstalk_reach": 10**6}}, "settings.config.crosstalk_reach"),
    (
        "synthetic",
        {"config": {"carrier_band_hz": [20.0, INF]}},
        "settings.config.carrier_band_hz.1",
    ),
    ("synthetic", {"bogus": 1}, "settings.bogus"),
    ("keyboard", {"config": {"tau_s": 1e9}}, "settings.config.tau_s"),
    ("keyboard", {"config": {"timeout_s": NAN}}, "settings.config.timeout_s"),
    ("keyboard", {"config": {"max_drive": NAN}}, "settings.config.max_drive"),
    ("keyboard", {"seed": 2**40}, "settings.seed"),
    ("lsl", {"resolve_timeout_s": 0}, "settings.resolve_timeout_s"),
    ("lsl", {"resolve_timeout_s": 1e9}, "settings.resolve_timeout_s"),
    ("lsl", {"resolve_timeout_s": NAN}, "settings.resolve_timeout_s"),
    ("lsl", {"name": "x" * 10_000}, "settings.name"),
    ("lsl", {"stream_type": ""}, "settings.stream_type"),
    ("replay", {"file": "a.csv", "fs_hz": 0}, "settings.fs_hz"),
    ("replay", {"file": "a.csv", "fs_hz": NAN}, "settings.fs_hz"),
    ("replay", {"file": "a.csv", "realtime": "no"}, "settings.realtime"),
    ("replay", {"file": "a.csv", "loop": 2}, "settings.loop"),
    ("replay", {"file": ""}, "settings.file"),
    ("replay", {}, "settings.file"),
    ("myo", {"tty": "x" * 1000}, "settings.tty"),
    ("virtual", {"contact_deg": NAN}, "settings.contact_deg"),
    ("virtual", {"contact_deg": 0}, "settings.contact_deg"),
    ("virtual", {"dt_s": 0}, "settings.dt_s"),
    ("virtual", {"start_deg": INF}, "settings.start_deg"),
    ("virtual", {"seed": -5}, "settings.seed"),
    ("virtual", {"strategy": {"x": [1.0, NAN]}}, "settings.strategy.x.1"),
]


def _clock() -> float:
    return 0.0


@pytest.mark.parametrize(("kind", "settings", "field"), BAD)
def test_bad_source_settings_are_refused_naming_the_field(
    tmp_path: Path, kind: str, settings: dict[str, Any], field: str
) -> None:
    with pytest.raises(SourceSettingsError) as info:
        make_source(kind, settings, _clock, tmp_path)
    assert str(info.value).startswith(field + ":"), str(info.value)


def test_period_zero_no_longer_reaches_the_stream(tmp_path: Path) -> None:
    """The probe's case end to end: what was accepted is refused; the bound is what
    keeps the stream finite (a small positive period still gives finite EMG)."""
    with pytest.raises(SourceSettingsError, match=r"^settings\.period_s:"):
        make_source("synthetic", {"period_s": 0}, _clock, tmp_path)
    t = [0.0]
    src = make_source("synthetic", {"period_s": 0.5, "seed": 1}, lambda: t[0], tmp_path)
    src.start()
    try:
        t[0] = 2.0
        chunk = src.read()
        assert chunk.samples.shape[0] > 0 and np.isfinite(chunk.samples).all()
    finally:
        src.stop()


@pytest.mark.parametrize(
    ("kind", "settings", "cls"),
    [
        ("synthetic", {}, "SyntheticSource"),
        (
            "synthetic",
            {"period_s": 4, "level": 0.3, "seed": 2, "config": {"fs_hz": 200}},
            "SyntheticSource",
        ),
        ("keyboard", {"seed": 3, "config": {"tau_s": 0.1}}, "KeyboardMouseSource"),
        ("lsl", {"name": "Myo", "resolve_timeout_s": 1.0}, "LslSource"),
        ("myo", {}, "MyoSource"),
    ],
)
def test_good_settings_still_build_a_source(
    tmp_path: Path, kind: str, settings: dict[str, Any], cls: str
) -> None:
    # Built, not started (an LSL stream is resolved and a Myo opened on start).
    assert type(make_source(kind, settings, _clock, tmp_path)).__name__ == cls
