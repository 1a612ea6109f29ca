"""The virtual participant's ticks while the acquisition cue is shown, stepped in Python.

Outside the trial blocks the participant follows the cue (``CueFollower``) instead of
reaching; those ticks are few and are not compiled: each one samples the wrist with
the motion capture when due, lets the follower observe the cue and steps the body.
They write the same state the compiled reads use (the drives not yet turned into EMG,
the tick counter, the motion-capture ring), so the two alternate on one tick grid.

``CueTicks`` is a part of ``VirtualParticipantSource`` (a base class it inherits), kept
in its own module for size: its methods work on the source's own state.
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


class CueTicks:
    """The source's ticks while a cue is shown (the module docstring)."""

    def _follow_cue(
        self: VirtualParticipantSource,
        n_due: int,
        cue: tuple[float, float],
        instruction: str | None,
    ) -> None:
        """Step the source through ticks ``self._k .. n_due - 1`` following ``cue`` (fe, urd)
        [rad] and its co-contraction ``instruction``."""
        self._sync_counters()
        if not self._following:
            self.follower.reset(self._t0 + self._k * self.dt_s, self.intended_angle)
            self._following = True
            self._reached = False
        emg = self._emg
        r = emg.n_drives
        self._drives = room(self._drives, r, n_due - self._k)
        f, body, drives = self.follower, self._body, self._drives
        per_tick = self.participant.mocap_fs_hz * self.dt_s  # motion-capture samples per tick
        for k in range(self._k, n_due):
            t = self._t0 + k * self.dt_s
            if k >= self._mocap_k:  # a motion-capture sample of the state at this tick
                self._measure(t)
                self._mocap_j += 1
                self._mocap_k = round(self._mocap_j / per_tick)
            f.observe(t, cue[0], cue[1], instruction)
            q, dq, _ = f.intent(t)
            qa, dqa, ddqa = f.intent(t, self._lead)
            self._q_int = q
            drives[r] = body.step(qa, dqa, ddqa, q, dq, f.cocontraction, f.q_urd_rad)
            r += 1
        emg.n_drives = r
        self._k = n_due
        self._cnt[rk.C_K] = n_due
        self._kernel_args()

    def _measure(self: VirtualParticipantSource, t_s: float) -> None:
        """One motion-capture sample of the wrist now, where the compiled reads keep theirs."""
        fe, urd = self._mocap.measure(self._body.q, self._body.q_urd)
        V = self._V
        V[rk.V_MEAS_FE], V[rk.V_MEAS_URD], V[rk.V_MEAS_SHOWN] = fe, urd, 1.0
        self._measured = (fe, urd)
        rk.ring_push(self._mring, self._cnt, t_s, fe, urd)
