"""B's per-window prediction with less Python around the same numpy operations: the
same numbers, bit for bit, as the code it replaced (the references below: ``predict``
and ``b_on_features`` as they were at a3baf63, in behaviour), over random MLPs of every
activation, with and without input columns and lags."""

from __future__ import annotations

from dataclasses import replace
from itertools import pairwise

import numpy as np
import pytest

from server.control import FilteredDerivative, PdGains
from server.dynamics import JointCoefficients
from server.intent._b import BModel, BState, b_initial_state, b_on_features
from server.intent._mlp import MlpWeights, _activate


def reference_predict(mlp: MlpWeights, x: np.ndarray) -> np.ndarray:
    z = (np.atleast_2d(np.asarray(x, dtype=np.float64)) - mlp.x_mean) / mlp.x_scale
    last = len(mlp.weights) - 1
    for i, (w, b) in enumerate(zip(mlp.weights, mlp.biases, strict=True)):
        z = z @ w + b
        if i < last:
            z = _activate(z, mlp.activation)
    y = z[:, 0] * mlp.y_scale + mlp.y_mean
    return y if np.ndim(x) == 2 else y[:1]


def reference_on_features(state: BState, row_norm: np.ndarray, model: BModel) -> BState:
    x = np.asarray(row_norm, dtype=np.float64).ravel()
    row = tuple(float(v) for v in (x if model.inputs is None else x[list(model.inputs)]))
    history = (row, *state.history)[: model.mlp.n_lags]
    history = history + (history[-1],) * (model.mlp.n_lags - len(history))
    q_r = float(reference_predict(model.mlp, np.concatenate(history))[0])
    q_r = min(max(q_r, -model.q_limit_rad), model.q_limit_rad)
    deriv = FilteredDerivative(model.feature_step_s, model.derivative_cutoff_hz)
    dq_r, z = deriv.step(q_r, state.deriv_z)
    return replace(state, q_r_rad=q_r, dq_r_rad_s=float(dq_r), deriv_z=float(z), history=history)


def _mlp(
    rng: np.random.Generator, n_in: int, hidden: tuple[int, ...], act: str, n_lags: int
) -> MlpWeights:
    sizes = (n_in * n_lags, *hidden, 1)
    ws = tuple(rng.normal(0.0, 1.0 / np.sqrt(a), (a, b)) for a, b in pairwise(sizes))
    bs = tuple(rng.normal(0.0, 0.1, b) for b in sizes[1:])
    x_mean = rng.normal(0.0, 0.2, sizes[0])
    x_scale = rng.uniform(0.5, 2.0, sizes[0])
    return MlpWeights(ws, bs, act, x_mean, x_scale, 0.0, 0.7, n_lags)


@pytest.mark.parametrize("act", ["relu", "tanh", "logistic", "identity"])
@pytest.mark.parametrize("hidden", [(), (16,), (64, 64)])
def test_predict_one_equals_predict(act: str, hidden: tuple[int, ...]) -> None:
    rng = np.random.default_rng(3)
    mlp = _mlp(rng, 8, hidden, act, 2)
    for _ in range(50):
        x = rng.uniform(-0.2, 1.2, 16)
        assert mlp.predict_one(x) == float(reference_predict(mlp, x)[0])
        assert type(mlp.predict_one(x)) is float
        assert np.array_equal(mlp.predict(x), reference_predict(mlp, x))
    batch = rng.uniform(-0.2, 1.2, (7, 16))
    assert np.array_equal(mlp.predict(batch), reference_predict(mlp, batch))


@pytest.mark.parametrize("inputs", [None, (0, 2, 3, 5, 6, 7)])
@pytest.mark.parametrize("n_lags", [1, 3])
def test_b_on_features_equals_the_reference(inputs: tuple[int, ...] | None, n_lags: int) -> None:
    rng = np.random.default_rng(11)
    n_in = 8 if inputs is None else len(inputs)
    # Illustrative joint values (not a fitted model); the clamp at q_limit is reached.
    model = BModel(
        mlp=_mlp(rng, n_in, (64, 64), "relu", n_lags),
        gains=PdGains(),
        joint=JointCoefficients(0.05, 1.2, 0.3),
        q_limit_rad=0.1,
        inputs=inputs,
    )
    a = b = b_initial_state(model, 0.1)
    centre = float(model.mlp.predict(rng.uniform(0.0, 1.0, n_in * n_lags))[0])
    model = replace(model, mlp=replace(model.mlp, y_mean=-centre))  # q_r about 0
    clamped = 0
    for i in range(300):
        row = rng.uniform(0.0, 1.0, 8)
        a = b_on_features(a, row, model)
        b = reference_on_features(b, row, model)
        assert a == b, f"window {i}"
        assert all(type(v) is float for v in (a.q_r_rad, a.dq_r_rad_s, a.deriv_z))
        clamped += abs(a.q_r_rad) == 0.1
    assert 0 < clamped < 300
