"""What one 1 ms step of either method reports (the loop stores and shows it)."""

from __future__ import annotations

from dataclasses import dataclass, fields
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


# The slots' own setters, in the fields' order: they bypass the frozen ``__setattr__``
# that the generated ``__init__`` goes through once per field (``object.__setattr__``).
_SET = tuple(StepSignals.__dict__[f.name].__set__ for f in fields(StepSignals))
_NEW = object.__new__


def step_signals(
    q_r_rad: float,
    dq_r_rad_s: float,
    q_f_rad: float,
    dq_f_rad_s: float,
    tau_r_nm: float,
    tau_f_nm: float,
    tau_ext_nm: float,
    k_nm_rad: float,
    d_nm_s_rad: float,
    activations: tuple[float, ...] = (),
) -> StepSignals:
    """``StepSignals(...)`` with the fields in their order, for the loop's hot path (one
    per engine tick): the same frozen instance (equal field by field, ``tests/intent/
    test_step_signals.py``) at under half the construction cost."""
    s: StepSignals = _NEW(StepSignals)
    a, b, c, d, e, f, g, h, i, j = _SET
    a(s, q_r_rad)
    b(s, dq_r_rad_s)
    c(s, q_f_rad)
    d(s, dq_f_rad_s)
    e(s, tau_r_nm)
    f(s, tau_f_nm)
    g(s, tau_ext_nm)
    h(s, k_nm_rad)
    i(s, d_nm_s_rad)
    j(s, activations)
    return s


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
