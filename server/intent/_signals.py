"""What one 1 ms step of either method reports (the loop stores and shows it)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True, slots=True)
class StepSignals:
    """Signals after one step. Angles [rad], velocities [rad/s], torques [N·m],
    K [N·m/rad], D [N·m·s/rad]. ``activations``: (2,) for M (extensor, flexor),
    empty for B.
    """

    q_r_rad: float
    dq_r_rad_s: float
    q_f_rad: float
    dq_f_rad_s: float
    tau_r_nm: float
    tau_f_nm: float
    tau_ext_nm: float
    k_nm_rad: float
    d_nm_s_rad: float
    activations: tuple[float, ...] = ()


class IntentController(Protocol):
    """Method M or B behind one interface (what the runtime's tick calls).

    ``on_features`` takes a new normalised feature vector (all channels, (c,)),
    zero-order held until the next; ``step`` advances the framework by one fixed
    step (1 ms) under the external torque and returns the signals.
    """

    method: str
    dt_s: float

    def reset(self, q0_rad: float = 0.0) -> None: ...

    def on_features(self, row_norm: NDArray[np.float64]) -> None: ...

    def step(self, tau_ext_nm: float) -> StepSignals: ...
