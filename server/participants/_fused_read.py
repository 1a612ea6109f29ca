"""A read of the reaching participant and its EMG's features as ONE compiled call.

Per engine tick the runtime's front end read the participant (``participant_read``),
wrapped the new samples in a chunk, checked their types and shapes, and handed them to
the features pipeline, whose ``live_step`` is a second compiled call: two dispatches,
~30 array arguments unboxed, and a dozen Python steps between. :func:`read_features`
is ``participant_read`` followed, when it wrote samples, by ``live_step`` on exactly
those rows of the EMG's output blocks, with the pipeline's own state arrays
(``LivePipeline.fast_args``): the same two kernels in the same order on the same
arrays, so the same numbers.

``live_step`` either completes the chunk (rows >= 0, state updated) or refuses it with
nothing touched (the quality stage has something to handle, or the chunk is too long):
then the caller hands the samples to ``LivePipeline.process`` as before.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from server.acquisition import tick_emg_out
from server.features import live_step

from ._reach_kernel import participant_read

FEATURES_NOT_RUN = -4  # no samples, or a status for Python: live_step was not called


@njit(cache=True, nogil=True)
def read_features(
    n_due: int, cursor: float, target: float, emg_now_s: float, V: np.ndarray,
    SP: np.ndarray, PS: np.ndarray, PI: np.ndarray, ring: np.ndarray, zbuf: np.ndarray,
    S: np.ndarray, bring: np.ndarray, P: np.ndarray, Z: np.ndarray, mnoise: np.ndarray,
    cnt: np.ndarray, mring: np.ndarray, drives: np.ndarray, F: np.ndarray, C: np.ndarray,
    z: np.ndarray, sos: np.ndarray, zi: np.ndarray, mix: np.ndarray, mix2: np.ndarray,
    forms: np.ndarray, tout: np.ndarray, xout: np.ndarray, LF: np.ndarray,
    LI: np.ndarray, fsos: np.ndarray, fzi: np.ndarray, work: np.ndarray,
) -> tuple[int, int]:  # fmt: skip
    """``participant_read``'s result r (same arguments, same meaning), and k: what
    ``live_step(t, x, LF, LI, fsos, fzi, work)`` returned for the r >> 1 samples the read
    wrote (``tout``/``xout`` rows), or ``FEATURES_NOT_RUN`` (r < 2: no samples, or a
    status for Python)."""
    r = participant_read(
        n_due, cursor, target, emg_now_s, V, SP, PS, PI, ring, zbuf, S, bring, P, Z,
        mnoise, cnt, mring, drives, F, C, z, sos, zi, mix, mix2, forms, tout, xout,
    )  # fmt: skip
    if r < 2:
        return r, FEATURES_NOT_RUN
    n = r >> 1
    o = tick_emg_out(C) - n
    k = live_step(tout[o : o + n], xout[o : o + n], LF, LI, fsos, fzi, work)
    return r, k
