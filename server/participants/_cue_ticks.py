"""The virtual participant's ticks while the acquisition cue is shown, stepped in Python.

Outside the trial blocks the participant follows the cue (``CueFollower``) instead of
reaching; those ticks are few and are not compiled: each one samples the wrist with
the motion capture when due, lets the follower observe the cue and steps the body.
They write the same state the compiled reads use (the drives not yet turned into EMG,
the tick counter, the motion-capture ring), so the two alternate on one tick grid.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from . import _reach_kernel as rk

if TYPE_CHECKING:
    from ._source import VirtualParticipantSource


def room(buf: np.ndarray, used: int, n: int) -> np.ndarray:
    """``buf`` (rows, m), or a larger copy of its first ``used`` rows if ``n`` more do
    not fit."""
    if used + n <= buf.shape[0]:
        return buf
    grown = np.zeros((max(used + n, 2 * buf.shape[0]), buf.shape[1]))
    grown[:used] = buf[:used]
    return grown


def follow_cue(
    src: VirtualParticipantSource,
    n_due: int,
    cue: tuple[float, float],
    instruction: str | None,
) -> None:
    """Step ``src`` through ticks ``src._k .. n_due - 1`` following ``cue`` (fe, urd)
    [rad] and its co-contraction ``instruction``."""
    src._sync_counters()
    if not src._following:
        src.follower.reset(src._t0 + src._k * src.dt_s, src.intended_angle)
        src._following = True
        src._reached = False
    emg = src._emg
    r = emg.n_drives
    src._drives = room(src._drives, r, n_due - src._k)
    f, body, drives = src.follower, src._body, src._drives
    per_tick = src.participant.mocap_fs_hz * src.dt_s  # motion-capture samples per tick
    for k in range(src._k, n_due):
        t = src._t0 + k * src.dt_s
        if k >= src._mocap_k:  # a motion-capture sample of the state at this tick
            _measure(src, t)
            src._mocap_j += 1
            src._mocap_k = round(src._mocap_j / per_tick)
        f.observe(t, cue[0], cue[1], instruction)
        q, dq, _ = f.intent(t)
        qa, dqa, ddqa = f.intent(t, src._lead)
        src._q_int = q
        drives[r] = body.step(qa, dqa, ddqa, q, dq, f.cocontraction, f.q_urd_rad)
        r += 1
    emg.n_drives = r
    src._k = n_due
    src._cnt[rk.C_K] = n_due
    src._kernel_args()


def _measure(src: VirtualParticipantSource, t_s: float) -> None:
    """One motion-capture sample of the wrist now, where the compiled reads keep theirs."""
    fe, urd = src._mocap.measure(src._body.q, src._body.q_urd)
    V = src._V
    V[rk.V_MEAS_FE], V[rk.V_MEAS_URD], V[rk.V_MEAS_SHOWN] = fe, urd, 1.0
    src._measured = (fe, urd)
    rk.ring_push(src._mring, src._cnt, t_s, fe, urd)
