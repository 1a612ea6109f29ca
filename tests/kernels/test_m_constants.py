"""M's live controller passes the MTUs' derived constants to the compiled step as two
arrays (a call's argument check is much cheaper for an array than for a 25-tuple): the
same numbers as the step called with ``eq.derive``'s tuples, as the training's batch
path calls it, bit for bit, over a block of steps under varying inputs and torques."""

from __future__ import annotations

import math

import numpy as np

from server.intent import build_m_model
from server.kernels import MController
from server.kernels._layout import N_OUT, ST_E
from server.kernels._m_kernel import step_m
from server.mtu import equations as eq


def test_step_with_constant_arrays_equals_the_tuples() -> None:
    model = build_m_model()
    ctrl = MController(model, extensor=0, flexor=1)
    st = ctrl.state.copy()  # the reference: the same start, stepped with the tuples
    delay = ctrl._delay.copy()
    out = np.zeros(N_OUT)
    c = (eq.derive(model.p[0]), eq.derive(model.p[1]))
    assert isinstance(c[0], tuple) and len(c[0]) == len(ctrl._c0)
    p, geom, act, joint, lim, opts = ctrl._args
    rng = np.random.default_rng(5)
    for i in range(3000):
        if i % 40 == 0:  # a new feature row every 40 steps (co-contraction about 0.4)
            u = 0.4 + 0.2 * math.sin(2 * math.pi * 0.05 * i * 1e-3)
            d = float(rng.normal(0.0, 0.02))
            ctrl.on_features(np.array([u - d, u + d]))
            st[ST_E], st[ST_E + 1] = ctrl.state[ST_E], ctrl.state[ST_E + 1]
        tau = float(rng.normal(0.0, 0.5))
        ctrl.step(tau)
        step_m(st, tau, c[0], c[1], p, geom, act, joint, lim, opts, delay, out)
        assert np.array_equal(ctrl.state, st, equal_nan=True), f"step {i}"
        assert np.array_equal(ctrl.last, out, equal_nan=True), f"step {i}"
        assert np.array_equal(ctrl._delay, delay), f"step {i}"
