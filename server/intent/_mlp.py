"""Inference of the baseline's MLP from plain arrays (no pickle, no scikit-learn).

The trainer (``server.training``) fits a scikit-learn ``MLPRegressor`` and exports
its weights to JSON; this module runs the same forward pass with numpy, so loading
a model file can never execute code and the live loop does not import sklearn.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

_ACTIVATIONS = ("relu", "tanh", "logistic", "identity")


class MlpModelError(ValueError):
    """A malformed MLP description (names the field)."""


@dataclass(frozen=True, slots=True)
class MlpWeights:
    """A feed-forward regressor ``y = out(W_L ... act(W_1 z + b_1) ...)``.

    ``x_mean``/``x_scale``: input standardisation, shape (n_in,); ``y_mean``,
    ``y_scale``: output de-standardisation (scalars). ``n_lags``: how many feature
    windows are stacked (newest first) to form the input; n_in = n_lags x channels.
    """

    weights: tuple[NDArray[np.float64], ...]
    biases: tuple[NDArray[np.float64], ...]
    activation: str
    x_mean: NDArray[np.float64]
    x_scale: NDArray[np.float64]
    y_mean: float
    y_scale: float
    n_lags: int

    @property
    def n_inputs(self) -> int:
        return int(self.weights[0].shape[0])

    def predict(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Predict q [rad] for inputs ``x`` of shape (n, n_in) or (n_in,)."""
        z = self._hidden(np.atleast_2d(np.asarray(x, dtype=np.float64)))
        y = z[:, 0] * self.y_scale + self.y_mean
        return y if np.ndim(x) == 2 else y[:1]

    def predict_one(self, x: NDArray[np.float64]) -> float:
        """``predict(x)[0]`` for one input ``x`` (n_in,) float64, as a float: the same
        array operations in the same shapes (so the same BLAS calls and numbers), the
        last scaling on the float (``tests/intent/test_mlp_predict.py``). The live loop
        makes one prediction per 40 ms feature window."""
        z = self._hidden(np.atleast_2d(x))
        return float(float(z[0, 0]) * self.y_scale + self.y_mean)

    def _hidden(self, x2: NDArray[np.float64]) -> NDArray[np.float64]:
        """The standardised inputs (n, n_in) through every layer: (n, 1)."""
        z = (x2 - self.x_mean) / self.x_scale
        ws, bs, act = self.weights, self.biases, self.activation
        last = len(ws) - 1
        for i in range(last):
            z = _activate(z @ ws[i] + bs[i], act)
        out: NDArray[np.float64] = z @ ws[last] + bs[last]
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "activation": self.activation,
            "weights": [w.tolist() for w in self.weights],
            "biases": [b.tolist() for b in self.biases],
            "x_mean": self.x_mean.tolist(),
            "x_scale": self.x_scale.tolist(),
            "y_mean": self.y_mean,
            "y_scale": self.y_scale,
            "n_lags": self.n_lags,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> MlpWeights:
        try:
            act = str(d["activation"])
            ws = tuple(np.asarray(w, dtype=np.float64) for w in d["weights"])
            bs = tuple(np.asarray(b, dtype=np.float64) for b in d["biases"])
            x_mean = np.asarray(d["x_mean"], dtype=np.float64)
            x_scale = np.asarray(d["x_scale"], dtype=np.float64)
            y_mean, y_scale, n_lags = float(d["y_mean"]), float(d["y_scale"]), int(d["n_lags"])
        except KeyError as exc:
            raise MlpModelError(f"mlp: missing field {exc.args[0]!r}") from None
        except (TypeError, ValueError) as exc:
            raise MlpModelError(f"mlp: malformed numeric field: {exc}") from None
        if act not in _ACTIVATIONS:
            raise MlpModelError(f"mlp.activation: {act!r} not in {_ACTIVATIONS}")
        if not ws or len(ws) != len(bs):
            raise MlpModelError("mlp.weights/biases: need the same, non-zero number of layers")
        for i, (w, b) in enumerate(zip(ws, bs, strict=True)):
            if w.ndim != 2 or b.shape != (w.shape[1],):
                raise MlpModelError(
                    f"mlp.weights[{i}]: shape {w.shape} does not fit bias {b.shape}"
                )
            if i and w.shape[0] != ws[i - 1].shape[1]:
                raise MlpModelError(
                    f"mlp.weights[{i}]: {w.shape[0]} inputs, "
                    f"previous layer gives {ws[i - 1].shape[1]}"
                )
        if ws[-1].shape[1] != 1:
            raise MlpModelError("mlp.weights[-1]: the output layer must have one unit")
        if x_mean.shape != (ws[0].shape[0],) or x_scale.shape != x_mean.shape:
            raise MlpModelError(f"mlp.x_mean/x_scale: expected shape ({ws[0].shape[0]},)")
        if np.any(x_scale <= 0) or y_scale <= 0:
            raise MlpModelError("mlp.x_scale/y_scale: must be > 0")
        if n_lags < 1 or ws[0].shape[0] % n_lags:
            raise MlpModelError(f"mlp.n_lags: {n_lags} does not divide {ws[0].shape[0]} inputs")
        arrays = (*ws, *bs, x_mean, x_scale)
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise MlpModelError("mlp: non-finite weight")
        return cls(ws, bs, act, x_mean, x_scale, y_mean, y_scale, n_lags)


def _activate(z: NDArray[np.float64], name: str) -> NDArray[np.float64]:
    if name == "relu":
        return np.maximum(z, 0.0)
    if name == "tanh":
        return np.tanh(z)
    if name == "logistic":
        return 1.0 / (1.0 + np.exp(-z))
    return z


def stack_lags(rows: NDArray[np.float64], n_lags: int) -> NDArray[np.float64]:
    """Stack each feature row with its ``n_lags - 1`` predecessors, newest first.

    rows: (n, c) -> (n, n_lags c); before the first row the first row is repeated
    (a causal start: the model never sees the future).
    """
    rows = np.asarray(rows, dtype=np.float64)
    if n_lags == 1:
        return rows
    padded = np.vstack([np.repeat(rows[:1], n_lags - 1, axis=0), rows])
    n = rows.shape[0]
    cols = [padded[n_lags - 1 - k : n_lags - 1 - k + n] for k in range(n_lags)]
    return np.hstack(cols)
