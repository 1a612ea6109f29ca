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

numba unboxes every array argument on every call (~0.1 µs each), so the nine small
arrays of the read that are never replaced (the read's scalars V, the policy's SP, PS,
the body's S, P, the EMG's F; the counters cnt, the policy's PI, the EMG's C) live in
two packed arrays (``pack_read_state``: their owners keep views of them) that the
kernel takes apart into the same views: the same memory, the same numbers.

Numba's on-disk cache is keyed by this file only: after a change to a kernel it
compiles in (``participant_read``, ``live_step``, the EMG's), delete
``server/participants/__pycache__/_fused_read.*.nb[ci]``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from server.acquisition import TICK_EMG_N_C as N_C
from server.acquisition import TICK_EMG_N_F as N_F
from server.acquisition import tick_emg_out
from server.features import live_step

from ._kernel import N_P, N_S
from ._policy_kernel import N_PI, N_PS, N_SP
from ._reach_kernel import N_CNT, N_V, participant_read

FEATURES_NOT_RUN = -4  # no samples, or a status for Python: live_step was not called

# The packed float64 vector FA: V, SP, PS, S, P, F; the packed int64 vector IA: cnt, PI, C.
FA_SP = N_V
FA_PS = FA_SP + N_SP
FA_S = FA_PS + N_PS
FA_P = FA_S + N_S
FA_F = FA_P + N_P
N_FA = FA_F + N_F
IA_PI = N_CNT
IA_C = IA_PI + N_PI
N_IA = IA_C + N_C


def pack_read_state(src: Any) -> tuple[np.ndarray, np.ndarray]:
    """(FA (N_FA,) float64, IA (N_IA,) int64): a started source's arrays that are never
    replaced, copied into two vectors whose views their owners keep from now on
    (``VirtualParticipantSource._V``/``_cnt``, its policy's SP/PS/PI, its body's and
    its EMG's ``place_state``)."""
    p, body, emg = src.policy, src._body, src._emg
    S, _, P, _ = body.kernel_arrays()
    F, C = emg.kernel_args()[:2]
    floats, ints = (src._V, p.SP, p.PS, S, P, F), (src._cnt, p.PI, C)
    if [a.shape for a in floats] != [(N_V,), (N_SP,), (N_PS,), (N_S,), (N_P,), (N_F,)] or [
        a.shape for a in ints
    ] != [(N_CNT,), (N_PI,), (N_C,)]:
        raise ValueError("pack_read_state: an array of the read has an unexpected shape")
    FA, IA = np.concatenate(floats), np.concatenate(ints)
    src._V, p.SP, p.PS = FA[:FA_SP], FA[FA_SP:FA_PS], FA[FA_PS:FA_S]
    body.place_state(FA[FA_S:FA_P], FA[FA_P:FA_F])
    src._cnt, p.PI = IA[:IA_PI], IA[IA_PI:IA_C]
    emg.place_state(FA[FA_F:], IA[IA_C:])
    return FA, IA


@njit(cache=True, nogil=True)
def read_features(
    n_due: int, cursor: float, target: float, emg_now_s: float, FA: np.ndarray,
    IA: np.ndarray, ring: np.ndarray, zbuf: np.ndarray, bring: np.ndarray, Z: np.ndarray,
    mnoise: np.ndarray, mring: np.ndarray, drives: np.ndarray, z: np.ndarray,
    sos: np.ndarray, zi: np.ndarray, mix: np.ndarray, mix2: np.ndarray, forms: np.ndarray,
    tout: np.ndarray, xout: np.ndarray, LF: np.ndarray, LI: np.ndarray, fsos: np.ndarray,
    fzi: np.ndarray, work: np.ndarray,
) -> tuple[int, int]:  # fmt: skip
    """``participant_read``'s result r (its arguments, V .. C taken from ``FA`` and
    ``IA``, see ``pack_read_state``), and k: what ``live_step(t, x, LF, LI, fsos, fzi,
    work)`` returned for the r >> 1 samples the read wrote (``tout``/``xout`` rows), or
    ``FEATURES_NOT_RUN`` (r < 2: no samples, or a status for Python)."""
    V, SP, PS, S, P, F = (
        FA[:FA_SP], FA[FA_SP:FA_PS], FA[FA_PS:FA_S], FA[FA_S:FA_P], FA[FA_P:FA_F], FA[FA_F:]
    )  # fmt: skip
    cnt, PI, C = IA[:IA_PI], IA[IA_PI:IA_C], IA[IA_C:]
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
