"""B's MLP for one feature window at a time, with fewer Python steps around the same
BLAS calls: the live loop's prediction (one per 40 ms window).

``MlpWeights.predict_one`` stays the readable definition. ``MlpOne.predict`` gives the
same float, bit for bit (``tests/intent/test_mlp_one.py``):

- the matrix products are numpy's own ``@`` on operands of the same shapes, dtype and
  layout ((1, n) C-contiguous rows, the model's weight arrays), so numpy makes the same
  BLAS calls on the same numbers;
- the elementwise parts (the standardisation, each hidden layer's bias and ReLU) run in
  one compiled call each instead of two or three numpy operations: each element is one
  IEEE subtraction and division, or one addition and a comparison, as in numpy; the
  ReLU keeps ``np.maximum(v, 0.0)``'s result for a NaN (the NaN itself) and for a
  signed zero (+0.0);
- the output layer's bias and scaling are float arithmetic on the single value, as
  ``predict_one`` does it.

Only the activations whose elementwise form is exact this way ("relu", "identity") take
the short path; "tanh" and "logistic" (numpy's own transcendental loops) keep
``predict_one``.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from ._mlp import MlpWeights

__all__ = ["MlpOne"]

_SHORT = ("relu", "identity")


@njit(cache=True, nogil=True)
def _standardize(x, mean, scale, out):
    """out[0, i] = (x[i] - mean[i]) / scale[i]: ``(x2 - x_mean) / x_scale`` per element."""
    for i in range(x.shape[0]):
        out[0, i] = (x[i] - mean[i]) / scale[i]


@njit(cache=True, nogil=True)
def _bias_relu(h, b, out):
    """out[0, j] = np.maximum(h[0, j] + b[j], 0.0): a NaN stays itself, -0.0 gives +0.0
    (numpy returns its second operand unless the first is greater or NaN)."""
    for j in range(h.shape[1]):
        v = h[0, j] + b[j]
        out[0, j] = v if (v > 0.0 or v != v) else 0.0


@njit(cache=True, nogil=True)
def _bias(h, b, out):
    """out[0, j] = h[0, j] + b[j] (the identity activation)."""
    for j in range(h.shape[1]):
        out[0, j] = h[0, j] + b[j]


class MlpOne:
    """One prediction at a time of ``mlp``, on preallocated (1, n) rows (not shared
    between threads: one per controller)."""

    __slots__ = ("_act", "_b_out", "_layers", "_mlp", "_short", "_y_mean", "_y_scale", "_z0")

    def __init__(self, mlp: MlpWeights) -> None:
        self._mlp = mlp
        # The compiled loops do not check bounds: only float64 arrays of consistent shapes
        # (what MlpWeights.from_dict admits) take the short path.
        self._short = mlp.activation in _SHORT and _consistent(mlp)
        self._act = _bias_relu if mlp.activation == "relu" else _bias
        ws, bs = mlp.weights, mlp.biases
        # (weights, bias, the layer's output row) of each hidden layer
        self._layers = tuple(
            (ws[i], bs[i], np.empty((1, ws[i].shape[1]))) for i in range(len(ws) - 1)
        )
        self._z0 = np.empty((1, mlp.x_mean.shape[0]))  # the standardised input row
        self._b_out = (ws[-1], float(bs[-1][0]))  # the output layer (one unit)
        self._y_mean, self._y_scale = mlp.y_mean, mlp.y_scale

    def predict(self, x: NDArray[np.float64]) -> float:
        """``mlp.predict_one(x)`` for one input ``x`` (n_in,) float64 [normalised]."""
        if not self._short or x.dtype != np.float64 or x.shape != self._z0.shape[1:]:
            return self._mlp.predict_one(x)  # (and its numpy error for a wrong shape)
        z = self._z0
        _standardize(x, self._mlp.x_mean, self._mlp.x_scale, z)
        act = self._act
        for w, b, h in self._layers:
            act(z @ w, b, h)
            z = h
        w_out, b_out = self._b_out
        # (z @ w + b)[0, 0] is one IEEE addition of two floats: here on the floats.
        y = float((z @ w_out)[0, 0]) + b_out
        return float(y * self._y_scale + self._y_mean)


def _consistent(mlp: MlpWeights) -> bool:
    """Every array float64, the layers chained, each bias one per unit, one output."""
    ws, bs = mlp.weights, mlp.biases
    arrays = (*ws, *bs, mlp.x_mean, mlp.x_scale)
    if not ws or len(ws) != len(bs) or any(a.dtype != np.float64 for a in arrays):
        return False
    n = mlp.x_mean.shape
    if len(n) != 1 or mlp.x_scale.shape != n or ws[0].ndim != 2 or ws[0].shape[0] != n[0]:
        return False
    for i, (w, b) in enumerate(zip(ws, bs, strict=True)):
        if w.ndim != 2 or b.shape != (w.shape[1],) or (i and w.shape[0] != ws[i - 1].shape[1]):
            return False
    return bool(ws[-1].shape[1] == 1)
