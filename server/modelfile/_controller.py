"""Build the live controller of a stored model: method M (compiled) or method B."""

from __future__ import annotations

from typing import Any

from server.intent import BController, IntentController

from ._channels import model_channel_map
from ._load import load_b, load_m


def make_controller(model_json: dict[str, Any], q0_rad: float = 0.0) -> IntentController:
    """An ``IntentController`` for a trained model file's JSON (``server.training``
    writes them): ``{"method": "M", "config": ..., "channel_map": {"extensor": 4,
    "flexor": 8}}`` gives the compiled ``MController`` reading those channels (1-based;
    ``_channels`` for files without a map); ``{"method": "B", "mlp": ..., ...}`` the
    ``BController``. Raises ``ValueError`` (``ModelFileError``) naming the field for a
    malformed model (nothing is run). Whether the map is the session's is the caller's
    check (``check_channel_map``).
    """
    method = model_json.get("method") if isinstance(model_json, dict) else None
    if method == "M":
        from server.kernels import MController  # numba-compiled: imported when needed

        model, _ = load_m(model_json)
        ch = model_channel_map(model_json)
        return MController(
            model, extensor=ch["extensor"] - 1, flexor=ch["flexor"] - 1, q0_rad=q0_rad
        )
    if method == "B":
        model_b, _ = load_b(model_json)
        return BController(model_b, q0_rad=q0_rad)
    raise ValueError(f"model: method: expected 'M' or 'B', got {method!r}")
