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

numba unboxes every array argument on every call (~0.1 µs each), so the fourteen
arrays of the read that are never replaced (the read's scalars V, the policy's SP, PS,
the body's S, P and delay line, the motion-capture ring, the EMG's F, mix, mix2; the
counters cnt, the policy's PI, the EMG's C and forms) live in two packed vectors
(``pack_read_state``: their owners keep views of them) that the kernel takes apart
into the same views (``_views``): the same memory, the same numbers.

numba stamps a cached kernel with its own file only, but the cache lives in a folder
named for the digest of every compiled package's sources (``server/__init__.py``), so
a change to any kernel this one compiles in compiles it afresh.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from server.acquisition import TICK_EMG_N_C as N_C
from server.acquisition import TICK_EMG_N_F as N_F
from server.acquisition import tick_emg_out
from server.features import live_step, live_views

from ._kernel import N_P, N_S
from ._policy_kernel import N_PI, N_PS, N_SP
from ._reach_kernel import N_CNT, N_V, participant_read

FEATURES_NOT_RUN = -4  # no samples, or a status for Python: live_step was not called

# The packed float64 vector FA: V, SP, PS, S, P, F, then (sizes in IA's header) the
# body's delay line bring (nd, 4), the motion-capture ring mring (cap, 3), the EMG's mix
# and mix2 (2-d). The packed int64 vector IA: cnt, PI, C, the header, the EMG's forms.
FA_SP = N_V
FA_PS = FA_SP + N_SP
FA_S = FA_PS + N_PS
FA_P = FA_S + N_S
FA_F = FA_P + N_P
FA_END = FA_F + N_F  # bring from here
IA_PI = N_CNT
IA_C = IA_PI + N_PI
IA_H = IA_C + N_C
H_ND, H_CAP, H_MIX_R, H_MIX_C, H_MIX2_R, H_MIX2_C, H_FORMS = 0, 1, 2, 3, 4, 5, 6
N_H = 7
IA_END = IA_H + N_H  # forms from here


def pack_read_state(src: Any) -> tuple[np.ndarray, np.ndarray]:
    """(FA float64, IA int64): a started source's arrays that are never replaced, copied
    into two vectors whose views their owners keep from now on (the source's ``_V``,
    ``_cnt``, ``_mring``, its policy's SP/PS/PI, its body's and its EMG's
    ``place_state``)."""
    p, body, emg = src.policy, src._body, src._emg
    S, bring, P, _ = body.kernel_arrays()
    F, C, _, _, _, mix, mix2, forms = emg.kernel_args()[:8]
    mring = src._mring
    floats, ints = (src._V, p.SP, p.PS, S, P, F), (src._cnt, p.PI, C)
    if (
        [a.shape for a in floats] != [(N_V,), (N_SP,), (N_PS,), (N_S,), (N_P,), (N_F,)]
        or [a.shape for a in ints] != [(N_CNT,), (N_PI,), (N_C,)]
        or bring.shape[1:] != (4,)
        or mring.shape[1:] != (3,)
        or mix.ndim != 2
        or mix2.ndim != 2
        or forms.ndim != 1
    ):
        raise ValueError("pack_read_state: an array of the read has an unexpected shape")
    head = np.array(
        [bring.shape[0], mring.shape[0], *mix.shape, *mix2.shape, forms.shape[0]], np.int64
    )
    FA = np.concatenate([*floats, bring.ravel(), mring.ravel(), mix.ravel(), mix2.ravel()])
    IA = np.concatenate([*ints, head, forms])
    V, SP, PS, S, P, F, bring, mring, mix, mix2, cnt, PI, C, forms = _views(FA, IA)
    src._V, src._cnt, src._mring, p.SP, p.PS, p.PI = V, cnt, mring, SP, PS, PI
    body.place_state(S, P, bring)
    emg.place_state(F, C, mix, mix2, forms)
    return FA, IA


@njit(cache=True, nogil=True, inline="always")
def _views(FA: np.ndarray, IA: np.ndarray) -> tuple[np.ndarray, ...]:
    """(V, SP, PS, S, P, F, bring, mring, mix, mix2, cnt, PI, C, forms): the views of
    ``pack_read_state``'s vectors (the kernel's, and the owners' through the same code)."""
    nd, cap = IA[IA_H + H_ND], IA[IA_H + H_CAP]
    r1, c1 = IA[IA_H + H_MIX_R], IA[IA_H + H_MIX_C]
    r2, c2 = IA[IA_H + H_MIX2_R], IA[IA_H + H_MIX2_C]
    o1 = FA_END + 4 * nd
    o2 = o1 + 3 * cap
    o3 = o2 + r1 * c1
    return (
        FA[:FA_SP], FA[FA_SP:FA_PS], FA[FA_PS:FA_S], FA[FA_S:FA_P], FA[FA_P:FA_F],
        FA[FA_F:FA_END], FA[FA_END:o1].reshape((nd, 4)), FA[o1:o2].reshape((cap, 3)),
        FA[o2:o3].reshape((r1, c1)), FA[o3 : o3 + r2 * c2].reshape((r2, c2)),
        IA[:IA_PI], IA[IA_PI:IA_C], IA[IA_C:IA_H], IA[IA_END : IA_END + IA[IA_H + H_FORMS]],
    )  # fmt: skip


@njit(cache=True, nogil=True)
def read_features(
    n_due: int, cursor: float, target: float, emg_now_s: float, FA: np.ndarray,
    IA: np.ndarray, ring: np.ndarray, zbuf: np.ndarray, Z: np.ndarray, mnoise: np.ndarray,
    drives: np.ndarray, z: np.ndarray, sos: np.ndarray, zi: np.ndarray, tout: np.ndarray,
    xout: np.ndarray, LW: np.ndarray, LI: np.ndarray, fzi: np.ndarray,
) -> tuple[int, int]:  # fmt: skip
    """``participant_read``'s result r (its arguments; V, SP, PS, PI, S, bring, P, cnt,
    mring, F, C, mix, mix2, forms taken from ``FA`` and ``IA``, see ``pack_read_state``),
    and k: what ``live_step(t, x, LF, LI, fsos, fzi, work)`` returned for the r >> 1
    samples the read wrote (``tout``/``xout`` rows), or ``FEATURES_NOT_RUN`` (r < 2: no
    samples, or a status for Python); ``(LW, LI, fzi)`` is ``LivePipeline.fast_args``
    (LF, fsos, work: ``live_views(LW, LI, fzi)``)."""
    V, SP, PS, S, P, F, bring, mring, mix, mix2, cnt, PI, C, forms = _views(FA, IA)
    r = participant_read(
        n_due, cursor, target, emg_now_s, V, SP, PS, PI, ring, zbuf, S, bring, P, Z,
        mnoise, cnt, mring, drives, F, C, z, sos, zi, mix, mix2, forms, tout, xout,
    )  # fmt: skip
    if r < 2:
        return r, FEATURES_NOT_RUN
    n = r >> 1
    o = tick_emg_out(C) - n
    LF, fsos, work = live_views(LW, LI, fzi)
    k = live_step(tout[o : o + n], xout[o : o + n], LF, LI, fsos, fzi, work)
    return r, k
