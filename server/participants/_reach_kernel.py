"""One read of the reaching participant as ONE compiled call (numba, no Python per tick).

:func:`reach_run` steps ticks ``k0 .. k0 + n - 1`` of ``dt_s`` with one screen (the
screen is sampled once per read): per tick, first the motion capture if a sample is
due (the state before the step), then the policy looks (``_policy_kernel``), the
intent at t and t + lead drives the body step (``_kernel.body_step``), and the drives
are recorded. This is ``VirtualParticipantSource._tick`` of the reaching path, with
the same arithmetic in the same order. :func:`participant_read` is a whole read: those
ticks, then the EMG of the drives (``tick_emg_into``, the samples of ``TickEmgSynth``),
so that a read costs one dispatch from Python.

Random numbers stay numpy's: the body's and the motion capture's blocks are drawn by
``VirtualBody`` / ``VirtualMocap`` exactly as when they step one at a time, and the
policy's come from its block buffer. The kernel never draws: when a tick would need a
new block (or a free row of the screen history) it stops before that tick and returns
why; the caller refills and calls again (``STATUS_*``). So a read is one call except
every 2048 ticks (a body block), every 1024 motion-capture samples, and when the
policy's buffer runs low.

Counters ``cnt`` (int64, N_CNT): body step index and noise row, motion-capture samples
taken, the tick of the next one and its noise row, records written, ticks stepped, and
the motion-capture ring's first row, rows held and rows dropped. The ring (cap, 3) keeps
the latest ``cap`` samples (t [s], FE [rad], URD [rad]) until the source's consumer
drains them; when it is full the oldest is overwritten and counted as dropped.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from server.acquisition import tick_emg_into, tick_emg_pending, tick_emg_set_pending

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

STATUS_ROOM = 5  # the drives do not fit: the caller grows them
STATUS_EMG = 16  # participant_read: -(STATUS_EMG + s) is tick_emg_into's status s

C_BODY_K, C_BODY_ZI, C_MOCAP_J, C_MOCAP_K, C_MOCAP_I, C_REC = 0, 1, 2, 3, 4, 5
C_K, C_RING_HEAD, C_RING_LEN, C_RING_DROP = 6, 7, 8, 9
N_CNT = 10

# Scalars of the read, packed (fewer arguments: numba's dispatch costs per argument).
V_T0, V_DT, V_LEAD = 0, 1, 2
V_MOCAP_FS_DT, V_MOCAP_SD, V_MOCAP_LEAK = 3, 4, 5
V_MEAS_FE, V_MEAS_URD, V_MEAS_SHOWN = 6, 7, 8  # the latest motion-capture sample
N_V = 9


@njit(cache=True, nogil=True)
def ring_push(mring: np.ndarray, cnt: np.ndarray, t_s: float, fe: float, urd: float) -> None:
    """Append a motion-capture sample to the ring (the oldest overwritten when full)."""
    cap = mring.shape[0]
    head, ln = cnt[C_RING_HEAD], cnt[C_RING_LEN]
    if ln == cap:
        r = head
        cnt[C_RING_HEAD] = (head + 1) % cap
        cnt[C_RING_DROP] += 1
    else:
        r = (head + ln) % cap
        cnt[C_RING_LEN] = ln + 1
    mring[r, 0], mring[r, 1], mring[r, 2] = t_s, fe, urd


@njit(cache=True, nogil=True)
def reach_run(
    k0: int, n: int, cursor: float, target: float, V: np.ndarray, SP: np.ndarray,
    PS: np.ndarray, PI: np.ndarray, ring: np.ndarray, zbuf: np.ndarray, S: np.ndarray,
    bring: np.ndarray, P: np.ndarray, Z: np.ndarray, mnoise: np.ndarray, cnt: np.ndarray,
    rec: np.ndarray, mring: np.ndarray,
) -> tuple[int, int, int]:  # fmt: skip
    """Step up to ``n`` ticks from tick ``k0`` with the screen's ``cursor`` and
    ``target`` [rad] (NaN: not shown); returns (ticks stepped, status, motion-capture
    samples taken, pushed to the ring ``mring`` (cap, 3): t [s], FE [rad], URD [rad]).

    ``rec`` (rows, 2): the drives (extensor, flexor) of tick j go to row ``cnt[C_REC]``
    (room for ``n`` rows is the caller's); ``S``, ``bring``, ``P``, ``Z``: the body's
    state, delay line, parameters and noise block (``_kernel``); ``mnoise`` (m, 2): the
    motion capture's noise block."""
    t0, dt, lead = V[V_T0], V[V_DT], V[V_LEAD]
    cursor_shown, target_shown = cursor == cursor, target == target  # NaN: not shown
    if not cursor_shown:
        cursor = 0.0
    if not target_shown:
        target = 0.0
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
            fe = q_fe + V[V_MOCAP_LEAK] * q_urd + s * mnoise[i, 0]
            urd = q_urd + s * mnoise[i, 1]
            ring_push(mring, cnt, t, fe, urd)
            V[V_MEAS_FE], V[V_MEAS_URD], V[V_MEAS_SHOWN] = fe, urd, 1.0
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
def participant_read(
    n_due: int, cursor: float, target: float, emg_now_s: float, V: np.ndarray,
    SP: np.ndarray, PS: np.ndarray, PI: np.ndarray, ring: np.ndarray, zbuf: np.ndarray,
    S: np.ndarray, bring: np.ndarray, P: np.ndarray, Z: np.ndarray, mnoise: np.ndarray,
    cnt: np.ndarray, mring: np.ndarray, drives: np.ndarray, F: np.ndarray, C: np.ndarray,
    z: np.ndarray, sos: np.ndarray, zi: np.ndarray, mix: np.ndarray, mix2: np.ndarray,
    forms: np.ndarray, tout: np.ndarray, xout: np.ndarray,
) -> int:  # fmt: skip
    """A whole read: the reaching ticks ``cnt[C_K] .. n_due - 1`` (:func:`reach_run`,
    their drives appended to ``drives`` behind those the EMG has not consumed yet),
    then, unless ``emg_now_s`` is NaN, the EMG due by ``emg_now_s``
    (``tick_emg_into`` on ``F`` .. ``xout``, ``TickEmgSynth.kernel_args``).

    Returns 2 n + m >= 0 for n EMG samples written and m = 1 if a motion-capture sample
    was taken (the latest in ``V[V_MEAS_*]``), or minus a status where Python must act
    and call again: ``STATUS_BODY_NOISE`` .. ``STATUS_ROOM`` (the ticks; those before it
    are stepped) or ``STATUS_EMG + s`` (``tick_emg_into``'s status s, every tick
    stepped)."""
    k = cnt[C_K]
    took = 0  # 1: a motion-capture sample was taken
    if k < n_due:
        pending = tick_emg_pending(C)
        if pending + n_due - k > drives.shape[0]:
            return -STATUS_ROOM
        cnt[C_REC] = pending
        done, status, n_mocap = reach_run(
            k, n_due - k, cursor, target, V, SP, PS, PI, ring, zbuf, S, bring, P, Z,
            mnoise, cnt, drives, mring,
        )  # fmt: skip
        cnt[C_K] = k + done
        tick_emg_set_pending(C, cnt[C_REC])
        if status != STATUS_DONE:
            return -status
        if n_mocap:
            took = 1
    if emg_now_s != emg_now_s:
        return took
    r = tick_emg_into(emg_now_s, F, C, drives, z, sos, zi, mix, mix2, forms, tout, xout)
    if r < 0:
        return r - STATUS_EMG
    return 2 * r + took


@njit(cache=True, nogil=True)
def observe_jit(
    SP: np.ndarray, PS: np.ndarray, PI: np.ndarray, ring: np.ndarray, zbuf: np.ndarray,
    t_s: float, cursor: float, cursor_shown: bool, target: float, target_shown: bool,
) -> None:  # fmt: skip
    """One compiled ``policy_observe`` (the policy alone, for :class:`CompiledPolicy`)."""
    policy_observe(SP, PS, PI, ring, zbuf, t_s, cursor, cursor_shown, target, target_shown)
