"""The simulated sources' muscles go on the protocol's map unless their settings name
channels (``runtime/_muscle_channels.py``); the placement reaches the sources the
engine's factory builds. The live block on such a source is in test_channel_map.py."""

from __future__ import annotations

from pathlib import Path

import pytest

from server.participants import ProfileError, make_virtual_source
from server.protocol import Channels
from server.runtime._muscle_channels import place_muscles
from server.runtime._source_settings import SourceSettingsError
from server.runtime._sources import make_source

MAP = Channels(extensor=3, flexor=6, baseline=(1, 2, 3, 6))


def _clock() -> float:
    return 0.0


@pytest.mark.parametrize(
    ("kind", "settings", "config_of"),
    [
        ("synthetic", {"seed": 2}, lambda src: src.config),
        ("keyboard", {"config": {"max_drive": 0.7}}, lambda src: src.config.emg),
        ("virtual", {"seed": 1}, lambda src: src.participant.emg),
    ],
)
def test_by_default_the_muscles_sit_on_the_protocols_channels(kind, settings, config_of) -> None:
    placed = place_muscles(kind, settings, MAP)
    assert placed.describe() == {"extensor": 3, "flexor": 6, "from": "protocol"}
    assert placed.warning is None
    source = make_source(kind, placed.settings, _clock, Path("/nonexistent"))
    assert config_of(source).source_channels == (2, 5)  # 0-based, extensor first
    # The other settings are kept, and the caller's dict is not changed.
    assert "source_channels" not in str(settings)
    if kind == "keyboard":
        assert source.config.max_drive == 0.7


def test_the_paper_map_gives_the_sources_their_old_channels() -> None:
    placed = place_muscles("synthetic", {}, Channels())
    assert make_source("synthetic", placed.settings, _clock, Path()).config.source_channels == (
        3,
        7,
    )


def test_channels_named_in_the_settings_win_with_a_warning() -> None:
    placed = place_muscles("synthetic", {"config": {"source_channels": [3, 7]}}, MAP)
    assert placed.describe() == {"extensor": 4, "flexor": 8, "from": "source settings"}
    assert placed.warning is not None
    assert "channel 4" in placed.warning and "extensor 3, flexor 6" in placed.warning
    src = make_source("synthetic", placed.settings, _clock, Path())
    assert src.config.source_channels == (3, 7)
    same = place_muscles("virtual", {"source_channels": [2, 5]}, MAP)
    assert same.warning is None and same.origin == "source settings"


@pytest.mark.parametrize(
    ("kind", "settings", "match"),
    [
        ("synthetic", {"config": {"source_channels": [2, 2]}}, "must differ"),
        ("synthetic", {"config": {"source_channels": [2]}}, r"\[extensor, flexor\]"),
        ("keyboard", {"config": {"emg": {"source_channels": [1, 2, 3]}}}, "config.emg"),
        ("virtual", {"source_channels": [-1, 2]}, "settings.source_channels"),
        ("virtual", {"source_channels": [True, 2]}, "settings.source_channels"),
    ],
)
def test_a_bad_explicit_placement_is_refused_by_name(kind, settings, match) -> None:
    with pytest.raises(SourceSettingsError, match=match):
        place_muscles(kind, settings, MAP)


def test_a_channel_beyond_the_source_is_refused_by_name() -> None:
    placed = place_muscles("synthetic", {"config": {"source_channels": [2, 8]}}, MAP)
    with pytest.raises(SourceSettingsError, match="source_channels"):
        make_source("synthetic", placed.settings, _clock, Path())
    with pytest.raises(SourceSettingsError, match="source_channels"):
        make_source("virtual", {"source_channels": [2, 64]}, _clock, Path())
    with pytest.raises(ProfileError, match="source_channels"):
        make_virtual_source({"source_channels": [2, 9]})


def test_other_sources_are_left_as_they_are() -> None:
    for kind, settings in (("replay", {"file": "x.csv"}), ("lsl", {}), ("myo", {})):
        placed = place_muscles(kind, settings, MAP)
        assert placed.settings == settings and placed.describe() is None
