"""The EMG channel map a model was trained with, and its check against a protocol's.

The protocol's ``[channels]`` (``server.protocol.Channels``, 1-based as printed on the
armband) is the one source of the map: training takes it from the dataset's protocol,
the model file records the part its method uses under ``channel_map``, and a model is
refused for a session whose protocol maps other channels.

- method M: ``{"extensor": 4, "flexor": 8}`` (the two MTUs' inputs, named);
- method B: ``{"baseline": [1, ..., 8]}`` (the MLP's inputs, in this order).

Files written before the map was recorded (no ``channel_map``) are read explicitly as
what their writer used: a ``channels`` list holds 0-based feature columns (M:
``[extensor, flexor]``; B: the inputs); without it, the only map any earlier training
used (M: extensor 4, flexor 8; B: every channel of its normaliser).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Literal

from server.protocol import Channels

from ._errors import ModelFileError

Method = Literal["M", "B"]
# What every training wrote before the map was recorded (features' constant, then).
_LEGACY_M = {"extensor": 4, "flexor": 8}


def channel_map(channels: Channels, method: Method) -> dict[str, Any]:
    """The part of a protocol's ``[channels]`` that ``method`` reads (1-based)."""
    if method == "M":
        return {"extensor": channels.extensor, "flexor": channels.flexor}
    return {"baseline": list(channels.baseline)}


def _one_based(values: Any, where: str) -> list[int]:
    if not isinstance(values, list | tuple) or not all(
        isinstance(c, int) and not isinstance(c, bool) and 1 <= c <= 64 for c in values
    ):
        raise ModelFileError(f"{where}: expected 1-based channel numbers, got {values!r}")
    return [int(c) for c in values]


def model_channel_map(doc: Mapping[str, Any], where: str = "model") -> dict[str, Any]:
    """The map a model file records (``channel_map``), or the one its writer used
    before maps were recorded (module docstring). ModelFileError names the field."""
    method = doc.get("method")
    if method not in ("M", "B"):
        raise ModelFileError(f"{where}: method: expected 'M' or 'B', got {method!r}")
    recorded = doc.get("channel_map")
    if recorded is not None:
        return _recorded_map(method, recorded, where)
    return _legacy_map(doc, method, where)


def _recorded_map(method: str, recorded: Any, where: str) -> dict[str, Any]:
    keys = ("extensor", "flexor") if method == "M" else ("baseline",)
    if not isinstance(recorded, dict) or set(recorded) != set(keys):
        raise ModelFileError(
            f"{where}: channel_map: method {method} records exactly {list(keys)}, got {recorded!r}"
        )
    if method == "M":
        ext, flex = _one_based([recorded["extensor"], recorded["flexor"]], f"{where}: channel_map")
        if ext == flex:
            raise ModelFileError(f"{where}: channel_map: extensor and flexor are both {ext}")
        return {"extensor": ext, "flexor": flex}
    base = _one_based(recorded["baseline"], f"{where}: channel_map.baseline")
    if not base or len(set(base)) != len(base):
        raise ModelFileError(f"{where}: channel_map.baseline: needs unique channels")
    return {"baseline": base}


def _legacy_map(doc: Mapping[str, Any], method: str, where: str) -> dict[str, Any]:
    """A format-1 file: its 0-based ``channels`` list, else what every training wrote."""
    legacy = doc.get("channels")
    if legacy is None:
        if method == "M":
            return dict(_LEGACY_M)
        norm = doc.get("normalizer")
        maxima = norm.get("max_per_channel") if isinstance(norm, dict) else None
        n = len(maxima) if isinstance(maxima, list) and maxima else 8
        return {"baseline": list(range(1, n + 1))}
    if not isinstance(legacy, list | tuple) or not all(
        isinstance(c, int) and not isinstance(c, bool) and 0 <= c < 64 for c in legacy
    ):
        raise ModelFileError(f"{where}: channels: expected 0-based channel indices, got {legacy!r}")
    if method == "M":
        if len(legacy) != 2 or legacy[0] == legacy[1]:
            raise ModelFileError(
                f"{where}: channels: expected two channel indices [extensor, flexor], "
                f"got {list(legacy)!r}"
            )
        return {"extensor": legacy[0] + 1, "flexor": legacy[1] + 1}
    return {"baseline": [c + 1 for c in legacy]}


def describe_map(mapping: Mapping[str, Any]) -> str:
    """``extensor 4, flexor 8`` or ``baseline [1, 2, ...]`` (1-based)."""
    return ", ".join(
        f"{k} {mapping[k]}" for k in ("extensor", "flexor", "baseline") if k in mapping
    )


def check_channel_map(
    doc: Mapping[str, Any], channels: Channels, where: str = "model", against: str = "the protocol"
) -> dict[str, Any]:
    """The model's map if it equals ``channels``' part for its method; else a
    ModelFileError naming both maps."""
    method = doc.get("method")
    ours = model_channel_map(doc, where)
    theirs = channel_map(channels, method)  # type: ignore[arg-type]
    if ours != theirs:
        raise ModelFileError(
            f"{where}: the {method} model was trained with channels {describe_map(ours)} "
            f"(1-based), but {against} maps {describe_map(theirs)}: train {method} on data "
            "recorded with this map, or use a protocol with the model's map"
        )
    return ours
