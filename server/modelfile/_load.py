"""The models of a trained-model file's JSON: method M's ``MModel`` and method B's
``BModel``, each with the normaliser it was trained with.

Shapes: ``{"method": "M", "config": MConfig, "normalizer": ..., "channel_map":
{"extensor": 4, "flexor": 8}, ...}`` (``server.intent``'s ``load_m_config`` reads these
too) and ``{"method": "B", "mlp": MlpWeights.to_dict(), "gains": PdGains, "controller":
{...}, "normalizer": ..., "channel_map": {"baseline": [1, ..., 8]}, ...}`` (the map:
``_channels``). Only numbers are parsed: nothing in a file is run.
"""

from __future__ import annotations

import math
from typing import Any

from pydantic import ValidationError

from server.control import PdGains
from server.dynamics import puma560
from server.features import Normalizer
from server.intent import BModel, MConfig, MlpModelError, MlpWeights, MModel, build_m_model

from ._channels import model_channel_map
from ._errors import ModelFileError


def _normalizer(doc: dict[str, Any], where: str) -> Normalizer:
    try:
        return Normalizer.model_validate(doc["normalizer"])
    except KeyError:
        raise ModelFileError(f"{where}: missing field 'normalizer'") from None
    except ValidationError as exc:
        raise ModelFileError(f"{where}: normalizer: {exc.errors()[0]['msg']}") from None


def load_m(doc: dict[str, Any], where: str = "model") -> tuple[MModel, Normalizer]:
    """The model and the normaliser of an M file."""
    if doc.get("method") != "M":
        raise ModelFileError(f"{where}: method is {doc.get('method')!r}, expected 'M'")
    try:
        config = MConfig.model_validate(doc["config"])
    except KeyError:
        raise ModelFileError(f"{where}: missing field 'config'") from None
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(x) for x in err["loc"])
        raise ModelFileError(f"{where}: config.{loc}: {err['msg']}") from None
    return build_m_model(config), _normalizer(doc, where)


def b_model_from(
    mlp: MlpWeights,
    gains: PdGains,
    controller: dict[str, Any],
    inputs: tuple[int, ...] | None = None,
) -> BModel:
    """A BModel with the Puma 560 joint (armature, as method M's default); ``inputs``:
    the 0-based feature columns the MLP reads (None: all)."""
    joint = puma560(armature=bool(controller.get("armature", True))).coefficients()
    return BModel(
        mlp=mlp,
        gains=gains,
        joint=joint,
        dt_s=float(controller.get("dt_s", 1e-3)),
        feature_step_s=float(controller.get("feature_step_s", 0.040)),
        derivative_cutoff_hz=float(controller.get("derivative_cutoff_hz", 2.0)),
        q_limit_rad=float(controller.get("q_limit_rad", math.radians(80.0))),
        inputs=inputs,
    )


def load_b(doc: dict[str, Any], where: str = "model") -> tuple[BModel, Normalizer]:
    """The model and the normaliser of a B file."""
    if doc.get("method") != "B":
        raise ModelFileError(f"{where}: method is {doc.get('method')!r}, expected 'B'")
    try:
        mlp = MlpWeights.from_dict(doc["mlp"])
        g = doc.get("gains", {})
        gains = PdGains.model_validate(
            {k: g[k] for k in ("k_b_nm_rad", "damping") if k in g} if isinstance(g, dict) else g
        )
    except KeyError:
        raise ModelFileError(f"{where}: missing field 'mlp'") from None
    except MlpModelError as exc:
        raise ModelFileError(f"{where}: {exc}") from None
    except ValidationError as exc:
        raise ModelFileError(f"{where}: gains: {exc.errors()[0]['msg']}") from None
    controller = doc.get("controller", {})
    if not isinstance(controller, dict):
        raise ModelFileError(f"{where}: controller: expected an object")
    inputs = tuple(c - 1 for c in model_channel_map(doc, where)["baseline"])
    normalizer = _normalizer(doc, where)
    if max(inputs) >= normalizer.n_channels:
        raise ModelFileError(
            f"{where}: channel_map.baseline: channel {max(inputs) + 1} beyond the "
            f"normaliser's {normalizer.n_channels} channels"
        )
    if mlp.n_inputs != len(inputs) * mlp.n_lags:
        raise ModelFileError(
            f"{where}: mlp: {mlp.n_inputs} inputs, but {len(inputs)} channels x {mlp.n_lags} lags"
        )
    return b_model_from(mlp, gains, controller, inputs), normalizer
