"""make_controller: stored model JSON -> the live controller of its method."""

from __future__ import annotations

import numpy as np
import pytest

from server.intent import BController, MConfig, build_m_model
from server.kernels import MController, simulate_batch
from server.modelfile import make_controller

NORMALIZER = {"max_per_channel": [1.0] * 8}


def _m_doc(**extra):
    doc = {"method": "M", "config": MConfig().model_dump(mode="json"), "channels": [3, 7]}
    return doc | {"normalizer": NORMALIZER} | extra


def test_m_model_gives_the_compiled_controller_reading_its_channels():
    ctrl = make_controller(_m_doc(channels=[2, 5]))
    assert isinstance(ctrl, MController)
    a_min = MConfig().activation.a_min
    q = [ctrl.step(0.0).q_f_rad]  # one step at rest under the activation floor
    row = np.full(8, 0.9)  # the other channels must be ignored
    row[2], row[5] = 0.40, 0.42
    ctrl.on_features(row)
    q += [ctrl.step(0.0).q_f_rad for _ in range(399)]
    rows = np.vstack([[a_min, a_min], np.tile([0.40, 0.42], (399, 1))])
    ref = simulate_batch(build_m_model(), rows, 1)
    np.testing.assert_allclose(q, ref.q_f_rad, rtol=0, atol=1e-14)


def test_b_model_gives_the_pd_controller():
    w1 = np.ones((8, 4)) * 0.01
    doc = {
        "method": "B",
        "mlp": {
            "activation": "relu",
            "weights": [w1.tolist(), np.ones((4, 1)).tolist()],
            "biases": [[0.0] * 4, [0.0]],
            "x_mean": [0.0] * 8,
            "x_scale": [1.0] * 8,
            "y_mean": 0.0,
            "y_scale": 1.0,
            "n_lags": 1,
        },
        "gains": {"k_b_nm_rad": 100.0, "damping": "paper"},
        "normalizer": NORMALIZER,
    }
    ctrl = make_controller(doc)
    assert isinstance(ctrl, BController)
    ctrl.on_features(np.full(8, 0.5))
    s = ctrl.step(0.0)
    assert s.k_nm_rad == 100.0
    assert s.q_r_rad == pytest.approx(8 * 0.01 * 0.5 * 4)  # relu(0.04) x 4 units x 1


@pytest.mark.parametrize(
    ("doc", "match"),
    [
        ({"method": "X"}, "method"),
        (_m_doc(channels=[3]), "channels"),
        ({"method": "M", "config": {"dt_s": -1}}, "dt_s"),
    ],
)
def test_bad_model_files_are_refused_by_field(doc, match):
    with pytest.raises(ValueError, match=match):
        make_controller(doc)
