"""B's per-window prediction on preallocated rows (``MlpOne``, ``BWindow``) against the
readable code it runs beside: ``MlpWeights.predict_one`` and ``b_on_features`` (and the
references of ``test_mlp_predict``, the code of a3baf63 in behaviour). Equal floats and
states, bit for bit, over random MLPs of every activation, with and without input
columns and lags, and the ReLU's special values (NaN, signed zeros, infinities)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from server.control import PdGains
from server.dynamics import JointCoefficients
from server.intent._b import BController, BModel, b_initial_state, b_on_features
from server.intent._mlp_one import MlpOne, _bias, _bias_relu
from tests.intent.test_mlp_predict import _mlp, reference_on_features, reference_predict


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


@pytest.mark.parametrize("act", ["relu", "tanh", "logistic", "identity"])
@pytest.mark.parametrize("hidden", [(), (16,), (64, 64)])
@pytest.mark.parametrize("n_lags", [1, 2])
def test_mlp_one_equals_predict_one(act: str, hidden: tuple[int, ...], n_lags: int) -> None:
    rng = np.random.default_rng(17)
    mlp = _mlp(rng, 8, hidden, act, n_lags)
    one = MlpOne(mlp)
    for i in range(200):
        x = rng.uniform(-0.2, 1.2, 8 * n_lags)
        if i % 50 == 7:
            x[3] = np.nan  # a NaN goes through every layer
        y = one.predict(x)
        assert type(y) is float
        ref = mlp.predict_one(x)
        assert _bits(np.array(y)) == _bits(np.array(ref)), (i, y, ref)
        assert _bits(np.array(y)) == _bits(reference_predict(mlp, x)[:1]), i


def test_bias_relu_equals_numpy_maximum() -> None:
    rng = np.random.default_rng(2)
    special = [0.0, -0.0, np.nan, -np.nan, np.inf, -np.inf, 1e-300, -1e-300, 5e-324, -5e-324]
    n = 3 * len(special) * len(special)  # every pair, at SIMD body and tail positions
    h = np.array([[a for a in special for _ in special] * 3])
    b = np.array([b for _ in special for b in special] * 3)
    h = np.concatenate([h, rng.normal(0.0, 1.0, (1, 37))], axis=1)
    b = np.concatenate([b, rng.normal(0.0, 1.0, 37)])
    assert h.shape == (1, n + 37)
    out = np.empty_like(h)
    # NaN + NaN: which operand's sign the sum keeps is the add loop's choice, and numpy's own
    # differs between versions (2.2 keeps the other operand's sign than 2.4): there the sum
    # must be a NaN; everywhere else the bits must agree.
    both_nan = np.isnan(h) & np.isnan(b)
    with np.errstate(invalid="ignore"):
        _bias_relu(h, b, out)
        _same_bits(out, np.maximum(h + b, 0.0), both_nan)
        _bias(h, b, out)
        _same_bits(out, h + b, both_nan)


def _same_bits(got: np.ndarray, want: np.ndarray, nan_only: np.ndarray) -> None:
    assert np.isnan(got[nan_only]).all() and np.isnan(want[nan_only]).all()
    assert np.array_equal(_bits(got)[~nan_only], _bits(want)[~nan_only])


@pytest.mark.parametrize("act", ["relu", "tanh"])
@pytest.mark.parametrize("inputs", [None, (0, 2, 3, 5, 6, 7)])
@pytest.mark.parametrize("n_lags", [1, 3])
def test_controller_window_equals_b_on_features(
    act: str, inputs: tuple[int, ...] | None, n_lags: int
) -> None:
    rng = np.random.default_rng(23)
    n_in = 8 if inputs is None else len(inputs)
    # Illustrative joint values (not a fitted model); the clamp at q_limit is reached.
    model = BModel(
        mlp=_mlp(rng, n_in, (64, 64), act, n_lags),
        gains=PdGains(),
        joint=JointCoefficients(0.05, 1.2, 0.3),
        q_limit_rad=0.1,
        inputs=inputs,
    )
    centre = float(model.mlp.predict(rng.uniform(0.0, 1.0, n_in * n_lags))[0])
    model = replace(model, mlp=replace(model.mlp, y_mean=-centre))  # q_r about 0
    ctrl = BController(model, 0.1)
    a = b = b_initial_state(model, 0.1)
    clamped = 0
    rows = rng.uniform(0.0, 1.0, (300, 8))
    for i in range(300):
        row = rows[i] if i % 2 else rows[i].copy()  # a row of a block, or its own array
        ctrl.on_features(row)
        a = b_on_features(a, row, model)
        b = reference_on_features(b, row, model)
        assert ctrl.state == a == b, f"window {i}"
        assert all(type(v) is float for v in (ctrl.state.q_r_rad, ctrl.state.dq_r_rad_s))
        clamped += abs(a.q_r_rad) == 0.1
    assert 0 < clamped < 300


def test_a_wrong_input_or_an_inconsistent_mlp_takes_predict_one() -> None:
    rng = np.random.default_rng(5)
    mlp = _mlp(rng, 8, (16,), "relu", 1)
    one = MlpOne(mlp)
    assert one.predict(np.full((1, 8), 0.3)) == mlp.predict_one(np.full((1, 8), 0.3))
    for bad in (np.zeros(9), np.zeros(7)):
        with pytest.raises(ValueError) as want:
            mlp.predict_one(bad)
        with pytest.raises(ValueError) as got:
            one.predict(bad)
        assert str(got.value) == str(want.value)
    x32 = rng.uniform(0.0, 1.0, 8).astype(np.float32)
    assert one.predict(x32) == mlp.predict_one(x32)
    # a bias one short (MlpWeights built directly, not through from_dict): numpy's error
    short = replace(mlp, biases=(mlp.biases[0][:-1], mlp.biases[1]))
    with pytest.raises(ValueError):
        MlpOne(short).predict(rng.uniform(0.0, 1.0, 8))
