"""Compiled rest equilibrium of both MTUs: what the training's width constraint needs
per evaluation (``server.training._cost.width_excess``), without the Python-mode
Newton of ``equilibrium_l_ce`` (~150 us per call pair; compiled ~1 us).

The same ``register_jitable`` functions as the readable path; compiled they give the
same numbers bit for bit (tests/kernels/test_rest.py compares them).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from server.mtu import equations as eq
from server.mtu import mtu_kinematics


@njit(cache=True, nogil=True)
def rest_l_ce(q_rad, a, p, geom):
    """l_CE [m] of each MTU at its isometric equilibrium at joint angle ``q_rad`` under
    activation ``a``, and ok (1.0/0.0) per MTU: float64 array (2, 2), rows (l_ce, ok).
    p (2, 19) parameter vectors; geom (2, 3) the MTUs' geometry rows."""
    out = np.empty((2, 2))
    for i in range(2):
        l_mtu, _, _ = mtu_kinematics(q_rad, geom[i, 0], geom[i, 1], geom[i, 2])
        l_ce, ok = eq.equilibrium_l_ce(l_mtu, a, p[i])
        out[0, i] = l_ce
        out[1, i] = 1.0 if ok else 0.0
    return out
