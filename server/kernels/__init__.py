"""Compiled (numba) batch simulation of the framework, for training and analysis.

The same step as the readable ``server.intent.m_step``, ordered over arrays and
compiled; the equations themselves are the shared ``register_jitable`` functions
of ``server.mtu``, ``server.dynamics`` and ``server.control``. ``C_*``: the entries of
the result vector (``N_COST``) of ``cost_batch``.
"""

from ._batch import cost_batch, simulate_batch, steps_per_feature_row
from ._controller import MController
from ._layout import (
    C_D_VIOL,
    C_FALLBACK,
    C_K_VIOL,
    C_MAX_ABS_TAU_F,
    C_MAX_TENDON_STRAIN,
    C_N,
    C_NEWTON_FAIL,
    C_NO_EQUILIBRIUM,
    C_NONFINITE,
    C_SSE_QF,
    C_SSE_QR,
    N_COST,
    N_OUT,
    N_STATE,
)
from ._rest import rest_l_ce

__all__ = [
    "C_D_VIOL",
    "C_FALLBACK",
    "C_K_VIOL",
    "C_MAX_ABS_TAU_F",
    "C_MAX_TENDON_STRAIN",
    "C_N",
    "C_NEWTON_FAIL",
    "C_NONFINITE",
    "C_NO_EQUILIBRIUM",
    "C_SSE_QF",
    "C_SSE_QR",
    "N_COST",
    "N_OUT",
    "N_STATE",
    "MController",
    "cost_batch",
    "rest_l_ce",
    "simulate_batch",
    "steps_per_feature_row",
]
