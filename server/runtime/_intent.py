"""The seam to the intent controllers (method M and method B) of ``server.intent``.

The engine codes against ``IntentControllerLike``: ``reset(q0_rad)``,
``on_features(row_norm (8,))`` (zero-order held until the next call) and
``step(tau_ext_nm) -> StepSignals`` advancing the simulation (intent model,
controller and plant) by one fixed 1 ms step. ``controller_factory(model_json)``
builds one from a stored model's JSON; the default one defers to
``server.modelfile.make_controller``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class StepSignalsLike(Protocol):
    """What one controller step returns (SI units). ``activations`` (2,) for M, empty for B.

    Read-only members, so a frozen dataclass (``server.intent.StepSignals``) conforms.
    """

    @property
    def q_r_rad(self) -> float: ...
    @property
    def dq_r_rad_s(self) -> float: ...
    @property
    def q_f_rad(self) -> float: ...
    @property
    def dq_f_rad_s(self) -> float: ...
    @property
    def tau_r_nm(self) -> float: ...
    @property
    def tau_f_nm(self) -> float: ...
    @property
    def k_nm_rad(self) -> float: ...
    @property
    def d_nm_s_rad(self) -> float: ...
    @property
    def activations(self) -> Sequence[float] | np.ndarray: ...


@runtime_checkable
class IntentControllerLike(Protocol):
    """Method M or B behind one interface (``server.intent.IntentController``)."""

    def reset(self, q0_rad: float = 0.0) -> None: ...

    def on_features(self, row_norm: np.ndarray) -> None: ...

    def step(self, tau_ext_nm: float) -> StepSignalsLike: ...


ControllerFactory = Callable[[dict[str, Any]], IntentControllerLike]


class ControllerUnavailableError(RuntimeError):
    """No controller can be built (``server.intent`` is missing or rejected the model)."""


def default_controller_factory(model_json: dict[str, Any]) -> IntentControllerLike:
    """``server.modelfile.make_controller(model_json)``; a clear error if it cannot be imported."""
    try:
        from server.modelfile import make_controller
    except ImportError as exc:
        raise ControllerUnavailableError(
            "server.modelfile.make_controller is not available; pass controller_factory to Engine"
        ) from exc
    return make_controller(model_json)
