"""Column layouts of the compiled kernels' state and output arrays.

State vector (float64, ``N_STATE``): the framework's state between steps, the
same content as ``server.intent.MState``. Output rows (``N_OUT``): every signal of
one step, ``server.intent.columns`` (the column form of ``server.intent.Trajectory``).
"""

from __future__ import annotations

# Output rows: the column form of ``server.intent.Trajectory``, owned by server.intent
# (its readable simulate writes them too); imported here for the kernels' modules.
from server.intent.columns import (  # noqa: F401
    N_OUT,
    O_A,
    O_D,
    O_D_M,
    O_D_T,
    O_D_VIOL,
    O_DDQ_R,
    O_DQ_F,
    O_DQ_R,
    O_E,
    O_F_CE,
    O_F_MTU,
    O_F_PEE,
    O_F_SDE,
    O_F_SEE,
    O_FALLBACK,
    O_K,
    O_K_FORCE,
    O_K_M,
    O_K_MTU,
    O_K_T,
    O_K_VIOL,
    O_L_CE,
    O_L_MTU,
    O_NEWTON_FAIL,
    O_Q_F,
    O_Q_R,
    O_R,
    O_T,
    O_TAU_EXT,
    O_TAU_F,
    O_TAU_R,
    O_TENDON_STRAIN,
)

# State vector.
ST_T = 0
ST_Q_R = 1
ST_DQ_R = 2
ST_Q_F = 3
ST_DQ_F = 4
ST_E = 5  # 2: held normalised input (ext, flex)
ST_L_CE = 7  # 2
ST_V = 9  # 2
ST_V_PREV = 11  # 2
ST_U1 = 13  # 2
ST_U2 = 15  # 2
ST_DELAY_POS = 17  # ring-buffer position of the delay lines
# sin and cos of q_r and q_f, computed once when q changes: the MTU geometry and the
# gravity terms share them (trigonometric calls were ~a quarter of a step's time).
ST_SIN_Q_R = 18
ST_COS_Q_R = 19
ST_SIN_Q_F = 20
ST_COS_Q_F = 21
N_STATE = 22

# Options vector (``MModel.options()``).
OPT_DT = 0
OPT_K_MIN = 1
OPT_CLAMP = 2
OPT_GRAVITY = 3
N_OPT = 4

# Cost result vector of ``cost_m``.
C_SSE_QF = 0
C_SSE_QR = 1
C_N = 2
C_K_VIOL = 3
C_D_VIOL = 4
C_FALLBACK = 5
C_NEWTON_FAIL = 6
C_MAX_TENDON_STRAIN = 7
C_NONFINITE = 8
C_NO_EQUILIBRIUM = 9
C_MAX_ABS_TAU_F = 10
N_COST = 11
