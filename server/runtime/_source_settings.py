"""The settings of each EMG source kind a clinician may select, as bounded pydantic models.

``select_source{kind, settings}`` arrives from a browser: every setting is checked here
(type, bounds, finite) before a source is built, and a bad one is refused with an error
that names it (``settings.period_s: ...``). The bounds are generous for real use and
keep the stream finite: a synthetic period of 0 s made the EMG NaN.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, StrictBool, ValidationError, model_validator

from server.acquisition import KeyboardMouseConfig, SyntheticEmgConfig

Seed = Annotated[int, Field(ge=0, le=2**32 - 1, strict=True)]
Channel0 = Annotated[int, Field(ge=0, le=63, strict=True)]  # 0-based EMG channel
_Name = Annotated[str, Field(min_length=1, max_length=128)]
_Tty = Annotated[str, Field(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9_./:-]+$")]


class _Settings(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class SyntheticSettings(_Settings):
    """Slow alternating flexion/extension drives through the EMG synthesiser."""

    config: SyntheticEmgConfig = SyntheticEmgConfig()
    period_s: Annotated[float, Field(ge=0.5, le=600.0)] = 6.0  # one flexion + extension
    level: Annotated[float, Field(ge=0.0, le=1.0)] = 0.6  # drive amplitude, fraction
    seed: Seed = 0

    @model_validator(mode="after")
    def _two_muscles(self) -> SyntheticSettings:
        # The drives are two columns, extensor then flexor (runtime/_sources.py).
        if self.config.n_sources != 2:
            raise ValueError("config.source_channels: need [extensor, flexor]")
        return self


class KeyboardSettings(_Settings):
    """Mouse/keyboard virtual EMG (``server.acquisition.keyboard``)."""

    config: KeyboardMouseConfig = KeyboardMouseConfig()
    seed: Seed = 0


class LslSettings(_Settings):
    """An LSL outlet found by name, type or source id."""

    name: _Name | None = None
    stream_type: _Name = "EMG"
    source_id: _Name | None = None
    resolve_timeout_s: Annotated[float, Field(ge=0.1, le=60.0)] = 5.0


class ReplaySettings(_Settings):
    """A recording under the data root's ``recordings/`` folder."""

    file: Annotated[str, Field(min_length=1, max_length=255)]
    fs_hz: Annotated[float, Field(gt=0.0, le=20_000.0)] = 200.0  # CSV files only
    realtime: StrictBool = True
    loop: StrictBool = False


class MyoSettings(_Settings):
    """The Myo armband over its serial dongle (None: the first one found)."""

    tty: _Tty | None = None


class VirtualSettings(_Settings):
    """The virtual participant (``server.participants.make_virtual_source``); ``profile``
    and ``strategy`` are preset names or documents checked by their own models."""

    profile: _Name | dict[str, Any] = "able"
    seed: Seed = 0
    strategy: _Name | dict[str, Any] = "keeps_low"
    contact_deg: Annotated[float, Field(gt=0.0, le=20.0)] = 1.4
    start_deg: Annotated[float, Field(ge=-90.0, le=90.0)] = 0.0
    dt_s: Annotated[float, Field(ge=1e-4, le=0.01)] = 0.001
    # Electrodes over [extensor, flexor]; the engine fills in the protocol's map.
    source_channels: tuple[Channel0, Channel0] | None = None


SETTINGS_MODELS: dict[str, type[_Settings]] = {
    "synthetic": SyntheticSettings,
    "keyboard": KeyboardSettings,
    "lsl": LslSettings,
    "replay": ReplaySettings,
    "myo": MyoSettings,
    "virtual": VirtualSettings,
}


class SourceSettingsError(ValueError):
    """The settings of a selected source are invalid; the message names the field."""


def _non_finite_path(value: Any, loc: tuple[str | int, ...]) -> tuple[str | int, ...] | None:
    if isinstance(value, float) and not math.isfinite(value):
        return loc
    items: Any = ()
    if isinstance(value, dict):
        items = value.items()
    elif isinstance(value, list | tuple):
        items = enumerate(value)
    for key, item in items:
        found = _non_finite_path(item, (*loc, key))
        if found is not None:
            return found
    return None


def validate_source_settings(kind: str, settings: dict[str, Any]) -> _Settings:
    """The validated settings of ``kind``; SourceSettingsError names the first bad field."""
    model = SETTINGS_MODELS.get(kind)
    if model is None:
        raise SourceSettingsError(f"kind: unknown source kind {kind!r}")
    # Free-form parts (a strategy document) must be finite too.
    bad = _non_finite_path(settings, ("settings",))
    if bad is not None:
        where = ".".join(str(p) for p in bad)
        raise SourceSettingsError(f"{where}: Input should be a finite number")
    try:
        return model.model_validate(settings)
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(p) for p in ("settings", *err["loc"]))
        raise SourceSettingsError(f"{where}: {err['msg']}") from None
