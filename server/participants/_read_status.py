"""Python's part of a compiled read of the virtual participant that stopped for it.

``participant_read`` (and the fused ``read_features``) never draw random numbers nor
allocate: when a tick needs a new block of normals, a larger buffer or the EMG's
warm-up, the call stops before it and returns minus a status. ``_resolve`` does
what the status asks (``_handle_status``) and calls ``participant_read`` again until the
read is done: every 2048 ticks (a body block), 1024 motion-capture samples, when the
policy's buffer runs low, and at the EMG's first sample, refills and new output blocks.

``ReadStatus`` is a part of ``VirtualParticipantSource`` (a base class it inherits), kept
in its own module for size: its methods work on the source's own state.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from . import _reach_kernel as rk
from ._cue_ticks import room
from ._reach_kernel import participant_read

if TYPE_CHECKING:
    from ._source import VirtualParticipantSource


class ReadStatus:
    """Python's part of the compiled reads' statuses (the module docstring)."""

    def _resolve(
        self: VirtualParticipantSource,
        r: int,
        now_s: float,
        n_due: int,
        cursor: float,
        target: float,
        emg_now_s: float,
    ) -> int | tuple[np.ndarray, np.ndarray]:
        """Python's part of the statuses r < 0 of a compiled read, calling
        ``participant_read`` again until it is done: its result (>= 0), or the EMG's
        numpy-path samples (t (n,) [s], x (n, c)) (the ticks then counted as stepped)."""
        self._measured_from_kernel()  # of the ticks before the status
        while r < 0:
            out = self._handle_status(-r, now_s, n_due)
            if out is not None:  # the EMG's numpy path
                self._k = max(self._k, n_due)
                self._measured_from_kernel()
                return out
            r = participant_read(n_due, cursor, target, emg_now_s, *self._args)
        self._measured_from_kernel()
        return r

    def _handle_status(
        self: VirtualParticipantSource, status: int, now_s: float, n_due: int
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Python's part of a ``participant_read`` status: a refill, a larger buffer, or
        the EMG's (its numpy path's samples, returned)."""
        if status >= rk.STATUS_EMG:
            out = self._emg.handle(status - rk.STATUS_EMG, now_s, self._drives)
            if out is None:
                self._kernel_args()
            return out
        cnt, body = self._cnt, self._body
        if status == rk.STATUS_BODY_NOISE:  # where VirtualBody.step draws its next block
            body.stepped(int(cnt[rk.C_BODY_K]) - body.steps, int(cnt[rk.C_BODY_ZI]))
            body.refill_noise()
            cnt[rk.C_BODY_ZI] = body.noise_row
            self._karr = body.kernel_arrays()
        elif status == rk.STATUS_MOCAP_NOISE:  # where VirtualMocap.measure draws
            self._mocap.refill()
            cnt[rk.C_MOCAP_I] = self._mocap.index
        elif status == rk.STATUS_NORMALS:
            self.policy.refill_normals()
        elif status == rk.STATUS_RING:
            self.policy.grow_history()
        else:  # STATUS_ROOM: the drives of the ticks left do not fit
            self._drives = room(self._drives, self._emg.n_drives, n_due - int(cnt[rk.C_K]))
        self._kernel_args()
        return None
