"""The column form of a ``Trajectory``: every signal of one step as one row of an
(N_OUT, n) float64 array, signal-major (one contiguous row per signal), and its
conversion to a ``Trajectory`` of views.

Both paths of method M write it: the readable ``simulate`` of this package and the
compiled kernels of ``server.kernels`` (which import these constants). Per-MTU
signals take two adjacent rows (extensor, flexor). Splitting a step-major (n, N_OUT)
array into columns cost ~40 % of a compiled simulation, hence this layout.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ._trajectory import Trajectory

# Output rows (one per signal; per-MTU signals take two).
O_T = 0
O_E = 1  # 2
O_A = 3  # 2
O_L_CE = 5  # 2
O_L_MTU = 7  # 2
O_F_CE = 9  # 2
O_F_PEE = 11  # 2
O_F_SEE = 13  # 2
O_F_SDE = 15  # 2
O_F_MTU = 17  # 2
O_K_M = 19  # 2
O_K_T = 21  # 2
O_D_M = 23  # 2
O_D_T = 25  # 2
O_R = 27  # 2
O_Q_R = 29
O_DQ_R = 30
O_DDQ_R = 31
O_Q_F = 32
O_DQ_F = 33
O_TAU_R = 34
O_K = 35
O_K_FORCE = 36
O_K_MTU = 37
O_D = 38
O_TAU_F = 39
O_TAU_EXT = 40
O_K_VIOL = 41
O_D_VIOL = 42
O_FALLBACK = 43
O_NEWTON_FAIL = 44
O_TENDON_STRAIN = 45  # 2: (l_MTU - l_CE - l_see0) / l_see0
N_OUT = 47


def trajectory_from_columns(out: NDArray[np.float64]) -> Trajectory:
    """A ``Trajectory`` of views into an (N_OUT, n) array of step outputs.

    Per-signal arrays are rows of ``out`` (contiguous, shape (n,)); per-MTU pairs are
    (n, 2) views of two adjacent rows (Fortran order).
    """

    def pair(c: int) -> NDArray[np.float64]:
        return out[c : c + 2].T

    def col(c: int) -> NDArray[np.float64]:
        return out[c]

    return Trajectory(
        t_s=col(O_T),
        e_norm=pair(O_E),
        activation=pair(O_A),
        l_ce_m=pair(O_L_CE),
        l_mtu_m=pair(O_L_MTU),
        f_ce_n=pair(O_F_CE),
        f_pee_n=pair(O_F_PEE),
        f_see_n=pair(O_F_SEE),
        f_sde_n=pair(O_F_SDE),
        f_mtu_n=pair(O_F_MTU),
        k_muscle_n_m=pair(O_K_M),
        k_tendon_n_m=pair(O_K_T),
        d_muscle_n_s_m=pair(O_D_M),
        d_tendon_n_s_m=pair(O_D_T),
        moment_arm_m=pair(O_R),
        q_r_rad=col(O_Q_R),
        dq_r_rad_s=col(O_DQ_R),
        ddq_r_rad_s2=col(O_DDQ_R),
        q_f_rad=col(O_Q_F),
        dq_f_rad_s=col(O_DQ_F),
        tau_r_nm=col(O_TAU_R),
        k_nm_rad=col(O_K),
        k_force_nm_rad=col(O_K_FORCE),
        k_mtu_nm_rad=col(O_K_MTU),
        d_nm_s_rad=col(O_D),
        tau_f_nm=col(O_TAU_F),
        tau_ext_nm=col(O_TAU_EXT),
        k_violations=int(out[O_K_VIOL].sum()),
        d_violations=int(out[O_D_VIOL].sum()),
        discriminant_fallbacks=int(out[O_FALLBACK].sum()),
        newton_failures=int(out[O_NEWTON_FAIL].sum()),
    )
