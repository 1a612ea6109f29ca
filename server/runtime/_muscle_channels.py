"""Where the simulated EMG sources put their muscles: on the session protocol's map.

The synthetic, keyboard/mouse and virtual-participant sources synthesise the EMG of an
extensor and a flexor on two of their channels. The protocol's ``[channels]`` is the one
map the controller, training and the stored ``u_ext``/``u_flex`` use, so unless the
clinician's settings name the channels themselves the engine fills them in from it (as
if the armband were put on as the protocol says). Channels named in the settings win;
they must be two different channels, and when they differ from the protocol's map the
selection carries a warning (M and B still read the protocol's channels).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from server.protocol import Channels
from server.runtime._source_settings import SourceSettingsError

# Where each simulated kind keeps its 0-based [extensor, flexor] channels in its settings.
MUSCLE_SETTING: dict[str, tuple[str, ...]] = {
    "synthetic": ("config", "source_channels"),
    "keyboard": ("config", "emg", "source_channels"),
    "virtual": ("source_channels",),
}


@dataclass(frozen=True, slots=True)
class MusclePlacement:
    """The settings to build the source from and where its muscles are.

    ``extensor``/``flexor`` are 1-based like the protocol's map (None: the source is not
    simulated, its channels are what the electrodes record); ``origin`` says who chose them.
    """

    settings: dict[str, Any]
    extensor: int | None = None
    flexor: int | None = None
    origin: Literal["protocol", "source settings"] | None = None
    warning: str | None = None

    def describe(self) -> dict[str, Any] | None:
        """JSON-able record for the stored source settings and ``source_selected``."""
        if self.origin is None:
            return None
        return {"extensor": self.extensor, "flexor": self.flexor, "from": self.origin}


def _get(settings: Mapping[str, Any], path: tuple[str, ...]) -> tuple[bool, Any]:
    node: Any = settings
    for key in path:
        if not isinstance(node, Mapping) or key not in node:
            return False, None
        node = node[key]
    return True, node


def _with(settings: Mapping[str, Any], path: tuple[str, ...], value: Any) -> dict[str, Any]:
    """A copy of ``settings`` with ``value`` at ``path`` (the nested dicts copied, never
    the caller's mutated); a part that is not a dict is left for validation to refuse."""
    out = dict(settings)
    head, rest = path[0], path[1:]
    if not rest:
        out[head] = value
        return out
    inner = out.get(head, {})
    if isinstance(inner, Mapping):
        out[head] = _with(inner, rest, value)
    return out


def place_muscles(kind: str, settings: Mapping[str, Any], channels: Channels) -> MusclePlacement:
    """The settings of a ``kind`` source with its muscles on the protocol's ``channels``
    unless ``settings`` name them; SourceSettingsError names a bad explicit setting."""
    path = MUSCLE_SETTING.get(kind)
    if path is None:
        return MusclePlacement(dict(settings))
    where = ".".join(("settings", *path))
    given, value = _get(settings, path)
    if not given:
        placed = [channels.extensor - 1, channels.flexor - 1]
        return MusclePlacement(
            _with(settings, path, placed), channels.extensor, channels.flexor, "protocol"
        )
    ok = (
        isinstance(value, list | tuple)
        and len(value) == 2
        and all(isinstance(c, int) and not isinstance(c, bool) and c >= 0 for c in value)
    )
    if not ok:
        raise SourceSettingsError(f"{where}: need [extensor, flexor], 0-based, got {value!r}")
    if value[0] == value[1]:
        raise SourceSettingsError(f"{where}: extensor and flexor must differ, got {value!r}")
    ext, flex = value[0] + 1, value[1] + 1
    warning = None
    if (ext, flex) != (channels.extensor, channels.flexor):
        warning = (
            f"{where} puts the simulated extensor on channel {ext} and the flexor on "
            f"channel {flex}, but the protocol maps extensor {channels.extensor}, flexor "
            f"{channels.flexor}: the controller and training read the protocol's channels"
        )
    return MusclePlacement(dict(settings), ext, flex, "source settings", warning)
