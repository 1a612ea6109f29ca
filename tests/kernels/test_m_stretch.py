"""M's compiled stretch (``MController.run_stretch``) against the same steps taken one
by one with ``MController.step`` and the stop rule written out in Python
(``tests/intent/_stretch_ref.py``): equal returns, signals and rows, bit for bit."""

from __future__ import annotations

import math

import numpy as np

from server.control import ForceField
from server.intent import build_m_model
from server.intent import stretch as sx
from server.kernels import MController
from tests.intent._stretch_ref import compare_stretches

FIELD = ForceField(magnitude_nm=4.0, half_width_rad=math.radians(8.0), ramp_rad=math.radians(2.0))


def _feed(ctrl: MController, i: int) -> None:
    """Co-contraction about 0.4 with a small flexor-extensor difference (test_kernel's
    input: the untrained default MTUs stay off the joint limits)."""
    t = i * 1e-3
    c = 0.4 + 0.2 * math.sin(2 * math.pi * 0.05 * t)
    d = 0.015 * math.sin(2 * math.pi * 0.2 * t)
    ctrl.on_features(np.array([c - d, c + d, 0.0]))


def test_m_stretch_equals_its_steps() -> None:
    model = build_m_model()
    statuses = compare_stretches(
        lambda: MController(model, extensor=0, flexor=1),
        _feed,
        FIELD.as_array(),
        sx.N_SIG,
        steps=8000,
        seed=0,
    )
    assert statuses[sx.DONE] > 20 and statuses[sx.STOP] > 20, statuses
    assert statuses[sx.BAIL] == 0  # M's compiled step never raises: it never bails
