"""Build the live controller of a stored model: method M (compiled) or method B."""

from __future__ import annotations

from typing import Any

from server.intent import BController, IntentController

from ._load import load_b, load_m


def make_controller(model_json: dict[str, Any], q0_rad: float = 0.0) -> IntentController:
    """An ``IntentController`` for a trained model file's JSON (``server.training``
    writes them): ``{"method": "M", "config": ..., "channels": [3, 7]}`` gives the
    compiled ``MController``; ``{"method": "B", "mlp": ..., ...}`` the ``BController``.
    Raises ``ValueError`` naming the field for a malformed model (nothing is run).
    """
    method = model_json.get("method") if isinstance(model_json, dict) else None
    if method == "M":
        from server.kernels import MController  # numba-compiled: imported when needed

        model, _ = load_m(model_json)
        channels = model_json.get("channels", [3, 7])
        if (
            not isinstance(channels, list | tuple)
            or len(channels) != 2
            or not all(isinstance(c, int) and 0 <= c < 64 for c in channels)
        ):
            raise ValueError(f"model: channels: expected two channel indices, got {channels!r}")
        return MController(model, channels=(int(channels[0]), int(channels[1])), q0_rad=q0_rad)
    if method == "B":
        model_b, _ = load_b(model_json)
        return BController(model_b, q0_rad=q0_rad)
    raise ValueError(f"model: method: expected 'M' or 'B', got {method!r}")
