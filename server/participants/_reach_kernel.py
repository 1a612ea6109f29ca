"""One read of the reaching participant as ONE compiled call (numba, no Python per tick).

:func:`reach_run` steps ticks ``k0 .. k0 + n - 1`` of ``dt_s`` with one screen (the
screen is sampled once per read): per tick, first the motion capture if a sample is
due (the state before the step), then the policy looks (``_policy_kernel``), the
intent at t and t + lead drives the body step (``_kernel.body_step``), and the drives
are recorded. This is ``VirtualParticipantSource._tick`` of the reaching path, with
the same arithmetic in the same order.

Random numbers stay numpy's: the body's and the motion capture's blocks are drawn by
``VirtualBody`` / ``VirtualMocap`` exactly as when they step one at a time, and the
policy's come from its block buffer. The kernel never draws: when a tick would need a
new block (or a free row of the screen history) it stops before that tick and returns
why; the caller refills and calls again (``STATUS_*``). So a read is one call except
every 2048 ticks (a body block), every 1024 motion-capture samples, and when the
policy's buffer runs low.

Counters ``cnt`` (int64, N_CNT): body step index and noise row, motion-capture samples
taken, the tick of the next one and its noise row, records written.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._kernel import S_Q, S_Q_URD, S_U_EXT, S_U_FLEX, body_step
from ._policy_kernel import (
    MAX_DRAWS_PER_TICK,
    PI_HEAD,
    PI_TAIL,
    PI_ZI,
    PI_ZN,
    PS_C,
    PS_Q_INT,
    policy_observe,
    sub_at,
)

STATUS_DONE, STATUS_BODY_NOISE, STATUS_MOCAP_NOISE, STATUS_NORMALS, STATUS_RING = 0, 1, 2, 3, 4

C_BODY_K, C_BODY_ZI, C_MOCAP_J, C_MOCAP_K, C_MOCAP_I, C_REC = 0, 1, 2, 3, 4, 5
N_CNT = 6

# Scalars of the read, packed (fewer arguments: numba's dispatch costs per argument).
V_T0, V_DT, V_LEAD, V_CURSOR, V_CURSOR_SHOWN, V_TARGET, V_TARGET_SHOWN = 0, 1, 2, 3, 4, 5, 6
V_MOCAP_FS_DT, V_MOCAP_SD, V_MOCAP_LEAK = 7, 8, 9
N_V = 10


@njit(cache=True, nogil=True)
def reach_run(
    k0: int, n: int, V: np.ndarray, SP: np.ndarray, PS: np.ndarray, PI: np.ndarray,
    ring: np.ndarray, zbuf: np.ndarray, S: np.ndarray, bring: np.ndarray, P: np.ndarray,
    Z: np.ndarray, mnoise: np.ndarray, cnt: np.ndarray, rec: np.ndarray, mout: np.ndarray,
) -> tuple[int, int, int]:  # fmt: skip
    """Step up to ``n`` ticks from tick ``k0``; returns (ticks stepped, status, motion-
    capture samples written to ``mout`` (n, 3): t [s], FE [rad], URD [rad]).

    ``rec`` (cap, 2): the drives (extensor, flexor) of tick j go to row ``cnt[C_REC]``;
    ``S``, ``bring``, ``P``, ``Z``: the body's state, delay line, parameters and noise
    block (``_kernel``); ``mnoise`` (m, 2): the motion capture's noise block."""
    t0, dt, lead = V[V_T0], V[V_DT], V[V_LEAD]
    cursor, cursor_shown = V[V_CURSOR], V[V_CURSOR_SHOWN] != 0.0
    target, target_shown = V[V_TARGET], V[V_TARGET_SHOWN] != 0.0
    cap = ring.shape[0]
    n_mocap = 0
    for j in range(n):
        k = k0 + j
        mocap_due = k >= cnt[C_MOCAP_K]
        # Stop before the tick if it would need something only Python provides.
        if cnt[C_BODY_ZI] >= Z.shape[0]:
            return j, STATUS_BODY_NOISE, n_mocap
        if mocap_due and cnt[C_MOCAP_I] >= mnoise.shape[0]:
            return j, STATUS_MOCAP_NOISE, n_mocap
        if PI[PI_ZN] - PI[PI_ZI] < MAX_DRAWS_PER_TICK:
            return j, STATUS_NORMALS, n_mocap
        if PI[PI_TAIL] - PI[PI_HEAD] >= cap:
            return j, STATUS_RING, n_mocap
        t = t0 + k * dt
        if mocap_due:  # VirtualMocap.measure of the state at this tick
            i = cnt[C_MOCAP_I]
            s = V[V_MOCAP_SD]
            q_fe, q_urd = S[S_Q], S[S_Q_URD]
            mout[n_mocap, 0] = t
            mout[n_mocap, 1] = q_fe + V[V_MOCAP_LEAK] * q_urd + s * mnoise[i, 0]
            mout[n_mocap, 2] = q_urd + s * mnoise[i, 1]
            n_mocap += 1
            cnt[C_MOCAP_I] = i + 1
            cnt[C_MOCAP_J] += 1
            cnt[C_MOCAP_K] = np.int64(np.rint(cnt[C_MOCAP_J] / V[V_MOCAP_FS_DT]))
        policy_observe(SP, PS, PI, ring, zbuf, t, cursor, cursor_shown, target, target_shown)
        q, dq, _ = sub_at(PS, t)
        qa, dqa, ddqa = sub_at(PS, t + lead)
        PS[PS_Q_INT] = q
        zi = cnt[C_BODY_ZI]
        body_step(S, bring, cnt[C_BODY_K], P, qa, dqa, ddqa, q, dq, PS[PS_C], 0.0, Z[zi])  # type: ignore[no-untyped-call]
        cnt[C_BODY_ZI] = zi + 1
        cnt[C_BODY_K] += 1
        r = cnt[C_REC]
        rec[r, 0], rec[r, 1] = S[S_U_EXT], S[S_U_FLEX]
        cnt[C_REC] = r + 1
    return n, STATUS_DONE, n_mocap


@njit(cache=True, nogil=True)
def observe_jit(
    SP: np.ndarray, PS: np.ndarray, PI: np.ndarray, ring: np.ndarray, zbuf: np.ndarray,
    t_s: float, cursor: float, cursor_shown: bool, target: float, target_shown: bool,
) -> None:  # fmt: skip
    """One compiled ``policy_observe`` (the policy alone, for :class:`CompiledPolicy`)."""
    policy_observe(SP, PS, PI, ring, zbuf, t_s, cursor, cursor_shown, target, target_shown)
