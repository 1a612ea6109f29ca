"""The equations of the Haeufle et al. 2014 MTU: the single source of truth.

Scalar functions decorated with ``numba.extending.register_jitable``: plain Python
when called from Python (``server.mtu.evaluate`` / ``integrate``), compiled inline
when called from an ``@njit`` kernel (``server.kernels``). They never raise:
degenerate cases return flags that callers count.

Two vectors: ``p``, the parameter vector (float64 array (19,) in the field order of
``MtuParams``, indices ``I_*``), and ``c = derive(p)``, a tuple of derived constants
(indices ``C_*``). Functions named ``*_c`` and the element functions take ``c``; the
top-level ``velocity``, ``mtu_state``, ``mtu_state_at_v``, ``be_step`` and
``equilibrium_l_ce`` take ``p`` (and call ``derive`` themselves, ~10 divisions). A
kernel that steps many times should call ``derive(p)`` once and use ``be_step_c``.

Contents (small modules, re-exported here):

- ``_elements``: ``derive``, ``f_isom``, ``f_pee``, ``f_see`` (value, slope),
  ``hill_concentric``, ``hill_eccentric`` (Hill constants and their l_CE slopes).
- ``_velocity``: ``quad_root`` (robust root, fallback flag), ``solve`` (closed-form v
  and its analytical dv/dl_CE on the branch used, with all element values),
  ``state_from_parts``, ``mtu_state_c``, ``mtu_state_at_v_c``, ``series``.
- ``_implicit``: ``be_step`` / ``be_step_c`` (backward Euler with Newton, optional
  clamp, returns the full new state), ``isometric_residual``, ``equilibrium_l_ce``.

Tuple layouts:

- ``velocity(l_ce, l_mtu, u, a, p) -> (v, dv_dl, fallback)``
- ``mtu_state(l_ce, l_mtu, u, a, p) -> (v, f_ce, f_pee, f_see, f_sde, f_isom, k_m, k_t,
  k_mtu, d_m, d_t, d_mtu, fallback)`` (indices ``S_*``)
- ``be_step(l_ce, v_ce, v_ce_prev, l_mtu_next, dl_mtu_next, a_next, dt, p, clamp)
  -> (l_ce, v, f_ce, f_pee, f_see, f_sde, f_isom, k_m, k_t, k_mtu, d_m, d_t, d_mtu,
  n_fallback, n_newton, status)`` (indices ``B_*``; ``(l_ce,) + mtu_state + (n_newton,
  status)``)
- ``equilibrium_l_ce(l_mtu, a, p) -> (l_ce, ok)``
"""

from __future__ import annotations

from numba.extending import register_jitable

from ._elements import *  # noqa: F403  (re-export: index constants, derive, elements)
from ._elements import derive
from ._implicit import (
    BE_MAX_ITER,
    BE_TOL_M,
    BE_TOL_TRAIN_M,
    CLAMP_HIGH_REL,
    CLAMP_LOW_REL,
    STATUS_CLAMPED,
    STATUS_NOT_CONVERGED,
    be_step,
    be_step_c,
    be_step_tol,
    equilibrium_l_ce,
    isometric_residual,
)
from ._velocity import (
    mtu_state_at_v_c,
    mtu_state_c,
    quad_root,
    series,
    solve,
    state_from_parts,
)

# Indices into the tuple returned by mtu_state / mtu_state_at_v.
S_V = 0
S_F_CE = 1
S_F_PEE = 2
S_F_SEE = 3
S_F_SDE = 4
S_F_ISOM = 5
S_K_M = 6
S_K_T = 7
S_K_MTU = 8
S_D_M = 9
S_D_T = 10
S_D_MTU = 11
S_FALLBACK = 12

# Indices into the tuple returned by be_step / be_step_c: (l_ce,) + mtu_state + 2.
B_L_CE = 0
B_V = 1
B_F_CE = 2
B_F_PEE = 3
B_F_SEE = 4
B_F_SDE = 5
B_F_ISOM = 6
B_K_M = 7
B_K_T = 8
B_K_MTU = 9
B_D_M = 10
B_D_T = 11
B_D_MTU = 12
B_N_FALLBACK = 13
B_N_NEWTON = 14
B_STATUS = 15


@register_jitable
def velocity(l_ce, l_mtu, u, a, p):
    """CE velocity and its l_CE slope: (v [m/s], dv/dl_CE [1/s], fallback 0/1)."""
    r = solve(l_ce, l_mtu, u, a, derive(p))
    return r[0], r[1], r[2]


@register_jitable
def mtu_state(l_ce, l_mtu, u, a, p):
    """Full state at the closed-form velocity (layout ``S_*``); MTU force = f_see + f_sde."""
    return mtu_state_c(l_ce, l_mtu, u, a, derive(p))


@register_jitable
def mtu_state_at_v(l_ce, l_mtu, u, a, v, p):
    """Full state at a prescribed CE velocity v (layout ``S_*``, fallback 0)."""
    return mtu_state_at_v_c(l_ce, l_mtu, u, a, v, derive(p))


__all__ = [
    "BE_MAX_ITER",
    "BE_TOL_M",
    "BE_TOL_TRAIN_M",
    "CLAMP_HIGH_REL",
    "CLAMP_LOW_REL",
    "STATUS_CLAMPED",
    "STATUS_NOT_CONVERGED",
    "be_step",
    "be_step_c",
    "be_step_tol",
    "derive",
    "equilibrium_l_ce",
    "isometric_residual",
    "mtu_state",
    "mtu_state_at_v",
    "mtu_state_at_v_c",
    "mtu_state_c",
    "quad_root",
    "series",
    "solve",
    "state_from_parts",
    "velocity",
]
