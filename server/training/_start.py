"""Where the annealing of M starts, as unit-box coordinates.

Three kinds (recorded in every model as ``optimiser.start``):

- ``default``: the model's default MTU parameters (``server.intent.default_mtu_params``
  for both MTUs; dual_annealing's ``x0``);
- ``random``: dual_annealing's own uniform draw (``AnnealSettings.start = "random"``);
- a **start file** (``server.protocol.MtuStart``, TOML) or an M model file (JSON): the
  parameters of an earlier training, e.g. ``protocols/mtu_start.toml``, trained on a
  virtual participant that takes part in no study (docs/training.md §4).

A start whose free values lie outside the searched box is an error naming the MTU and
the parameter (dual_annealing would clip it silently).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from server.intent import MConfig, build_m_model
from server.mtu import MtuParams
from server.protocol import MTU_PARAMETER_NAMES, MtuStart, load_start

from ._errors import TrainingSettingsError
from ._space import ParameterSpace

_TOL = 1e-9  # unit-box slack for values written with 17 significant digits


def read_start(path: str | Path) -> MtuStart:
    """A start from a start file (``.toml``) or from an M model file (``.json``)."""
    path = Path(path)
    if path.suffix.lower() != ".json":
        return load_start(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise TrainingSettingsError(f"{path}: cannot read a model file: {exc}") from None
    if not isinstance(doc, dict) or doc.get("method") != "M" or "config" not in doc:
        raise TrainingSettingsError(f"{path}: not an M model file (method 'M' with a config)")
    return start_from_model(doc, f"model file {path.name}")


def start_option(spec: str, option: str = "--start") -> tuple[str, MtuStart | None]:
    """A ``--start`` value -> (``AnnealSettings.start``, the start point or None).

    "default" and "random" name dual_annealing's own starts; anything else is a start
    file or an M model file (a missing one is a ``FileNotFoundError`` naming ``option``).
    """
    if spec in ("default", "random"):
        return spec, None
    if not Path(spec).is_file():
        raise FileNotFoundError(f"{option}: no such file: {spec}")
    return "default", read_start(spec)


def start_from_model(doc: dict[str, Any], source: str) -> MtuStart:
    """The trained MTU parameters of an M model document as a start."""
    cfg = doc["config"]
    return MtuStart(
        source=source,
        dataset_sha256=str(doc.get("dataset", {}).get("sha256", "")),
        extensor={n: float(cfg["extensor"][n]) for n in MTU_PARAMETER_NAMES},
        flexor={n: float(cfg["flexor"][n]) for n in MTU_PARAMETER_NAMES},
    )


def start_coordinates(start: MtuStart, space: ParameterSpace, base: MConfig) -> np.ndarray:
    """Unit-box coordinates (n,) of ``start``; values outside the box are an error."""
    ext = MtuParams.validated(dict(start.extensor), "start: extensor")
    flex = MtuParams.validated(dict(start.flexor), "start: flexor")
    p = build_m_model(base.model_copy(update={"extensor": ext, "flexor": flex})).p
    x = space.from_p(p, clip=False)
    out = [
        f"{label} (box coordinate {v:.4g})"
        for label, v in zip(space.labels, x, strict=True)
        if not -_TOL <= v <= 1.0 + _TOL
    ]
    if out:
        raise TrainingSettingsError(
            f"start ({start.source}): outside the searched bounds: {', '.join(out)}"
        )
    return np.clip(x, 0.0, 1.0)


def start_toml(start: MtuStart) -> str:
    """``start`` as a start file (TOML), values with full precision."""
    lines = [
        "# Start point of M's annealing (server.protocol.MtuStart): model values, SI units.",
        f"source = {json.dumps(start.source, ensure_ascii=False)}",
        f"dataset_sha256 = {json.dumps(start.dataset_sha256)}",
    ]
    for mtu in ("extensor", "flexor"):
        lines += ["", f"[{mtu}]"]
        lines += [f"{n} = {getattr(start, mtu)[n]!r}" for n in MTU_PARAMETER_NAMES]
    return "\n".join(lines) + "\n"
