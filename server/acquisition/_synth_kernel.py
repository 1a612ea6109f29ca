"""Compiled per-chunk arithmetic of the EMG synthesiser (numba).

A live chunk has 1-4 samples: numpy's per-call overhead (a dozen tiny array
operations, ``scipy.signal.sosfilt``'s validation and axis moves) was ~90 % of
the synthesiser's cost. These kernels do the element-wise work in one pass each
and reproduce today's arithmetic operation for operation (the same products in
the same order, no fused multiply-add: numba compiles without fastmath), so the
samples are bit for bit those of the numpy version (tested against it).

The two source-to-channel sums stay numpy matmuls in ``_synth_model``: BLAS may
sum (and fuse) in another order than a hand loop, and int8 rounding would turn
such last-bit differences into rare count flips.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def squared_drives(d: np.ndarray) -> np.ndarray:
    """``d * d`` (n, ns) for drives ``d`` (n, ns), raising ValueError unless every
    value is finite and in [0, 1] (a NaN fails both comparisons)."""
    n, ns = d.shape
    dd = np.empty((n, ns))
    for i in range(n):
        for j in range(ns):
            v = d[i, j]
            if not (v >= 0.0 and v <= 1.0):
                raise ValueError("drives: values must be finite and in [0, 1]")
            dd[i, j] = v * v
    return dd


@numba.njit(cache=True)
def carrier_products(
    d: np.ndarray, z: np.ndarray, sos: np.ndarray, zi: np.ndarray, scale: float, gain: float
) -> tuple[np.ndarray, np.ndarray]:
    """Band-limited carriers times drives: ``(p (n, ns), zi_out (n_sections, 2, ns))``.

    The carrier of source j is ``z[:, j]`` (the first ns columns of the chunk's
    white noise z (n, >= ns)) through the SOS cascade ``sos`` (n_sections, 6)
    from state ``zi`` (n_sections, 2, ns) (not modified), direct form II
    transposed as in ``scipy.signal.sosfilt``, times ``scale``; ``p = (gain * d)
    * carrier`` as numpy evaluates ``gain * d * carrier``.
    """
    n, ns = d.shape
    n_sec = sos.shape[0]
    zo = np.empty((n_sec, 2, ns))
    for s in range(n_sec):
        for j in range(ns):
            zo[s, 0, j] = zi[s, 0, j]
            zo[s, 1, j] = zi[s, 1, j]
    p = np.empty((n, ns))
    for j in range(ns):
        for i in range(n):
            v = z[i, j]
            for s in range(n_sec):
                y = sos[s, 0] * v + zo[s, 0, j]
                zo[s, 0, j] = sos[s, 1] * v - sos[s, 4] * y + zo[s, 1, j]
                zo[s, 1, j] = sos[s, 2] * v - sos[s, 5] * y
                v = y
            p[i, j] = (gain * d[i, j]) * (v * scale)
    return p, zo


@numba.njit(cache=True)
def add_noise_and_quantize(
    x: np.ndarray,
    dd_mix2: np.ndarray,
    z: np.ndarray,
    ns: int,
    gain: float,
    signal_noise: float,
    noise_floor: float,
    quantize: bool,
    lo: float,
    hi: float,
) -> None:
    """In place on ``x`` (n, nc), the mixed signal: add the signal-dependent noise
    ``(signal_noise * gain * sqrt(dd_mix2)) * z[:, ns:ns+nc]`` and the floor
    ``noise_floor * z[:, ns+nc:]``, then (``quantize``) round half to even and
    clip to [lo, hi], in the order the numpy version does it."""
    n, nc = x.shape
    for i in range(n):
        for k in range(nc):
            envelope = gain * np.sqrt(dd_mix2[i, k])
            v = x[i, k] + (signal_noise * envelope) * z[i, ns + k]
            v = v + noise_floor * z[i, ns + nc + k]
            if quantize:
                v = np.rint(v)
                if v < lo:
                    v = lo
                elif v > hi:
                    v = hi
            x[i, k] = v
