"""The compiled rest equilibrium (``rest_l_ce``) against the readable ``equilibrium_l_ce``
run as Python: the same numbers bit for bit (the width constraint's per-evaluation check
in server.training._cost uses the compiled one)."""

from __future__ import annotations

import numpy as np

from server.intent import build_m_model
from server.kernels import rest_l_ce
from server.mtu import equations as eq
from server.mtu import mtu_kinematics


def test_rest_l_ce_equals_the_python_equilibrium_bit_for_bit() -> None:
    model = build_m_model()
    rng = np.random.default_rng(3)
    a = model.config.activation.a_min
    for _ in range(20):
        # parameter vectors scattered around the defaults (+-30 %), like the annealer's
        p = model.p * rng.uniform(0.7, 1.3, model.p.shape)
        q = float(rng.uniform(-0.8, 0.8))
        got = rest_l_ce(q, a, p, model.geom)
        for i in range(2):
            l_mtu, _, _ = mtu_kinematics(q, *model.geom[i])
            l_ce, ok = eq.equilibrium_l_ce(l_mtu, a, p[i])
            assert got[0, i] == l_ce
            assert got[1, i] == (1.0 if ok else 0.0)


def test_rest_l_ce_reports_no_equilibrium() -> None:
    model = build_m_model()
    p = model.p.copy()
    p[:, eq.I_L_SEE0] = 10.0  # a tendon longer than the MTU: slack, no equilibrium
    got = rest_l_ce(0.0, 0.01, p, model.geom)
    assert list(got[1]) == [0.0, 0.0]
