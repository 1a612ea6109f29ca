"""Virtual motion capture: the wrist angle as a marker-based system measures it.

Sampled at its own rate (``mocap_fs_hz``) from the true wrist, with white
Gaussian noise of sd ``mocap_noise_rad`` per axis and a fraction ``urd_leak``
of the ulnar-radial deviation appearing in flexion-extension (marker
placement and joint-axis misalignment couple the two axes):

    q_fe_meas = q_fe + urd_leak q_urd + e_fe,   q_urd_meas = q_urd + e_urd
"""

from __future__ import annotations

import math

import numpy as np

from ._individual import Individual


def sample_ticks(t_s: np.ndarray, dt_s: float, fs_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Ticks (indices into ``t_s``) and times [s] of a stream at ``fs_hz`` starting at t = 0:
    sample j at j / fs_hz, taken from the nearest tick, while it lies within ``t_s``."""
    n = math.floor(t_s[-1] * fs_hz + 1e-9) + 1 if t_s.size else 0
    j = np.arange(n)
    k = np.minimum(np.rint(j / (fs_hz * dt_s)).astype(np.int64), t_s.size - 1)
    return k, j / fs_hz


def measure_angles(
    q_fe_rad: np.ndarray, q_urd_rad: np.ndarray, ind: Individual, rng: np.random.Generator
) -> np.ndarray:
    """Measured (FE, URD) [rad], shape (n, 2), of true angles ``q_fe_rad``, ``q_urd_rad`` (n,)."""
    e = ind.mocap_noise_rad * rng.standard_normal((q_fe_rad.shape[0], 2))
    return np.stack([q_fe_rad + ind.urd_leak * q_urd_rad + e[:, 0], q_urd_rad + e[:, 1]], axis=1)


class VirtualMocap:
    """Streaming form: ``measure(q_fe, q_urd)`` for one sample; noise drawn in blocks of
    ``block`` samples, so the values never depend on how the caller groups them.

    ``noise`` (block, 2) and ``index`` (its next row) are public so that the compiled
    read of the reaching participant (``_reach_kernel``) can take samples itself; it
    calls :meth:`refill` where ``measure`` would draw."""

    def __init__(self, ind: Individual, rng: np.random.Generator, block: int = 1024) -> None:
        self.ind = ind
        self._rng = rng
        self._blocksize = block
        self.noise = np.zeros((0, 2))
        self.index = 0

    def refill(self) -> None:
        """Draw the next block of unit normal numbers (block, 2)."""
        self.noise = self._rng.standard_normal((self._blocksize, 2))
        self.index = 0

    def measure(self, q_fe_rad: float, q_urd_rad: float) -> tuple[float, float]:
        if self.index >= self.noise.shape[0]:
            self.refill()
        e0, e1 = float(self.noise[self.index, 0]), float(self.noise[self.index, 1])
        self.index += 1
        s = self.ind.mocap_noise_rad
        return q_fe_rad + self.ind.urd_leak * q_urd_rad + s * e0, q_urd_rad + s * e1
