"""M's feature input reads the row's two channels from one ``tolist``: the same held
excitations as the per-channel code it replaced (the reference below: 5dd3f48's
``MController.on_features``, in behaviour): clipped to [a_min, 1], a non-finite value
holding the last one, the channels read where the model's map says."""

from __future__ import annotations

import math

import numpy as np

from server.intent import build_m_model
from server.kernels import MController
from server.kernels._layout import ST_E


def reference_on_features(ctrl: MController, state: np.ndarray, row_norm: np.ndarray) -> None:
    row = np.asarray(row_norm, dtype=np.float64)
    for i, ch in enumerate(ctrl.channels):
        v = float(row[ch])
        if not math.isfinite(v):
            continue
        state[ST_E + i] = min(max(v, ctrl._a_min), 1.0)


def test_on_features_equals_the_reference() -> None:
    ctrl = MController(build_m_model(), extensor=5, flexor=2)
    ref = ctrl.state.copy()
    rng = np.random.default_rng(9)
    special = [math.nan, math.inf, -math.inf, -0.0, 0.0, 1.0, 1.5, -0.3, 1e-9]
    for i in range(400):
        row = rng.uniform(-0.2, 1.3, 8)
        if i % 3 == 0:
            row[5] = special[i % len(special)]
        if i % 5 == 0:
            row[2] = special[(i // 5) % len(special)]
        feed = row if i % 2 else row.astype(np.float32)  # a float32 row is converted
        ctrl.on_features(feed)
        reference_on_features(ctrl, ref, feed)
        assert ctrl.state.tobytes() == ref.tobytes(), f"row {i}"
