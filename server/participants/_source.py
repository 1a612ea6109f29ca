"""The virtual participant as an EMG source: plugs into the runtime like an armband.

``read()`` advances the participant in ticks of ``dt_s`` up to ``clock()``: at
each tick it looks at the screen (``screen()``, called once per read), decides
(reaching policy, or cue follower while a cue is shown), steps its body, and
samples its wrist with the virtual motion capture; then it returns the raw EMG
samples due (``TickEmgSynth``: those of ``synthesize_emg_stream``, Myo-like, in one
compiled call). While no cue is shown (the trial blocks) a read's ticks are one
compiled call (``_reach_kernel``) on the policy's array state (``_policy_compiled``),
with the numbers of the readable :class:`ReachingPolicy`; the cue follower steps in
Python. The data depend only on the
tick grid and what the screen showed, never on how often ``read`` is called
(beyond the screen being sampled at the reads).

The screen callable returns a :class:`ScreenView`, or a pair ``(cursor_rad,
target_rad)`` (either may be None). ``true_angle`` is the wrist itself (an
"ideal decoder"); ``measured_angle`` the latest motion-capture sample (None for
a profile whose angle source is the cue: there is no wrist to measure);
``drain_mocap()`` returns the motion-capture samples since the last call.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from server.acquisition import (
    Clock,
    ConnectionState,
    EmgChunk,
    EmgSource,
    TickEmgSynth,
    default_channel_names,
)

from ._body import VirtualBody
from ._individual import (
    STREAM_EMG,
    STREAM_FOLLOW,
    STREAM_MOCAP,
    STREAM_MOTOR,
    STREAM_POLICY,
    STREAM_PROPRIO,
    Individual,
    participant_rng,
)
from ._live_follow import CueFollower
from ._mocap import VirtualMocap
from ._policy_compiled import CompiledPolicy
from ._reach_kernel import (
    C_BODY_K,
    C_BODY_ZI,
    C_MOCAP_I,
    C_MOCAP_J,
    C_MOCAP_K,
    C_REC,
    N_CNT,
    N_V,
    STATUS_BODY_NOISE,
    STATUS_DONE,
    STATUS_MOCAP_NOISE,
    STATUS_NORMALS,
    V_CURSOR,
    V_CURSOR_SHOWN,
    V_DT,
    V_LEAD,
    V_MOCAP_FS_DT,
    V_MOCAP_LEAK,
    V_MOCAP_SD,
    V_T0,
    V_TARGET,
    V_TARGET_SHOWN,
    reach_run,
)
from ._strategy import KEEPS_LOW, ReachingStrategy

PAPER_CONTACT_RAD = math.radians(1.4)  # (8 + 6) dp at 10 px/deg (protocols/paper.toml)


@dataclass(frozen=True, slots=True)
class ScreenView:
    """What the participant's screen shows: cursor and target [rad] (None: not shown), the
    acquisition cue (fe, urd) [rad] and its co-contraction instruction, if any."""

    cursor_rad: float | None = None
    target_rad: float | None = None
    cue_rad: tuple[float, float] | None = None
    instruction: str | None = None


ScreenFn = Callable[[], "ScreenView | tuple[float | None, float | None] | None"]
_View = tuple[float | None, float | None, tuple[float, float] | None, str | None]
_BLANK: _View = (None, None, None, None)


def _as_view(v: Any) -> _View:
    """(cursor, target, cue, instruction) of what ``screen()`` returned."""
    if v is None:
        return _BLANK
    if isinstance(v, ScreenView):
        return v.cursor_rad, v.target_rad, v.cue_rad, v.instruction
    cursor, target = v
    return cursor, target, None, None


def _room(buf: np.ndarray, used: int, n: int) -> np.ndarray:
    """``buf`` (rows, m), or a larger copy of its first ``used`` rows if ``n`` more do
    not fit."""
    if used + n <= buf.shape[0]:
        return buf
    grown = np.zeros((max(used + n, 2 * buf.shape[0]), buf.shape[1]))
    grown[:used] = buf[:used]
    return grown


class VirtualParticipantSource(EmgSource):
    """A seeded virtual participant behind the :class:`EmgSource` interface."""

    def __init__(
        self,
        participant: Individual,
        screen: ScreenFn | None = None,
        *,
        strategy: ReachingStrategy = KEEPS_LOW,
        clock: Clock | None = None,
        dt_s: float = 0.001,
        contact_rad: float = PAPER_CONTACT_RAD,
        start_rad: float = 0.0,
        packet_samples: int = 2,
    ) -> None:
        super().__init__(clock)
        if packet_samples < 1:
            raise ValueError(f"packet_samples: must be >= 1, got {packet_samples}")
        self.packet_samples = int(packet_samples)
        if not dt_s > 0:
            raise ValueError(f"dt_s: must be > 0, got {dt_s}")
        self.participant = participant
        self.strategy = strategy
        self.dt_s = float(dt_s)
        self.contact_rad = float(contact_rad)
        self.start_rad = float(start_rad)
        self._screen = screen
        self._lead = participant.feedforward_lead_s
        self._q_int = self.start_rad
        self._following = False
        self._measured: tuple[float, float] | None = None
        self._no_wrist = participant.angle_source == "cue"  # no wrist to measure
        self._ready = False  # policy, follower and body exist from start() on

    # --- description -------------------------------------------------------------------
    @property
    def fs_hz(self) -> float:
        return self.participant.emg.fs_hz

    @property
    def n_channels(self) -> int:
        return self.participant.emg.n_channels

    @property
    def channel_names(self) -> tuple[str, ...]:
        return default_channel_names(self.n_channels)

    def describe(self) -> dict:
        ind = self.participant
        return {
            "kind": "virtual",
            "profile": ind.profile,
            "seed": ind.seed,
            "strategy": self.strategy.model_dump(mode="json"),
            "dt_s": self.dt_s,
            "packet_samples": self.packet_samples,
            "contact_rad": self.contact_rad,
            "angle_source": ind.angle_source,
            "mocap_fs_hz": ind.mocap_fs_hz,
            "emg": ind.emg.model_dump(mode="json"),
            "time_base": "source clock",
        }

    def attach_screen(self, screen: ScreenFn | None) -> None:
        """Set (or replace) the callable that tells what the screen shows."""
        self._screen = screen

    # --- life cycle --------------------------------------------------------------------
    def start(self) -> None:
        if self._state is not ConnectionState.IDLE:
            return
        ind, seed, prof = self.participant, self.participant.seed, self.participant.profile
        self._t0 = float(self._clock())
        self._k = 0  # ticks stepped
        self._body = VirtualBody(
            ind,
            participant_rng(seed, prof, STREAM_MOTOR),
            participant_rng(seed, prof, STREAM_PROPRIO),
            dt_s=self.dt_s,
            q0_rad=self.start_rad,
        )
        lims = (0.95 * ind.extension_limit_rad, 0.95 * ind.flexion_limit_rad)
        self.policy = CompiledPolicy(
            self.strategy,
            participant_rng(seed, prof, STREAM_POLICY),
            contact_rad=self.contact_rad,
            start_rad=self.start_rad,
            limits_rad=lims,
            t0_s=self._t0,
            q0_rad=self.start_rad,
            dt_s=self.dt_s,
        )
        self.follower = CueFollower(ind, participant_rng(seed, prof, STREAM_FOLLOW), self._t0)
        self._following = False
        self._q_int = self.start_rad
        # the EMG of the drives, one compiled call per read (same samples as
        # synthesize_emg_stream on the nearest tick's drives, see TickEmgSynth)
        self._emg = TickEmgSynth(
            ind.emg,
            participant_rng(seed, prof, STREAM_EMG),
            t0_s=self._t0,
            dt_s=self.dt_s,
            packet_samples=self.packet_samples,
        )
        self._drives = np.zeros((256, 2))  # (ext, flex) per tick not yet consumed
        self._n_drives = 0
        self._mocap = VirtualMocap(ind, participant_rng(seed, prof, STREAM_MOCAP))
        self._mocap_j, self._mocap_k = 0, 0  # next motion-capture sample and its tick
        self._V = np.zeros(N_V)  # the compiled read's scalars (_reach_kernel)
        self._V[V_T0], self._V[V_DT], self._V[V_LEAD] = self._t0, self.dt_s, self._lead
        self._V[V_MOCAP_FS_DT] = ind.mocap_fs_hz * self.dt_s
        self._V[V_MOCAP_SD], self._V[V_MOCAP_LEAK] = ind.mocap_noise_rad, ind.urd_leak
        self._cnt = np.zeros(N_CNT, dtype=np.int64)
        # While _in_kernel, cnt holds the body's step and noise row, the motion capture's
        # samples taken, next tick and noise row (the compiled reads own them); Python's
        # copies are brought up to date before Python steps (_sync_counters).
        self._in_kernel = False
        self._karr = self._body.kernel_arrays()
        # motion-capture samples (t_s, fe_rad, urd_rad) since drain_mocap, in rows
        self._mbuf = np.zeros((256, 3))
        self._n_m = 0
        self._measured = None
        self._empty_chunk = EmgChunk.empty(self.n_channels)  # size 0: safe to share
        self._ready = True
        self._transition(ConnectionState.STREAMING, "connected", f"virtual {prof} seed {seed}")

    def stop(self) -> None:
        if self._state is not ConnectionState.STOPPED:
            self._transition(ConnectionState.STOPPED, "stopped")

    # --- the participant ---------------------------------------------------------------
    @property
    def true_angle(self) -> tuple[float, float]:
        """The wrist now (FE, URD) [rad] (+ = flexion / ulnar)."""
        if not self._ready:
            return self.start_rad, 0.0
        return self._body.q, self._body.q_urd

    @property
    def measured_angle(self) -> tuple[float, float] | None:
        """Latest motion-capture sample (FE, URD) [rad]; None without a wrist to measure."""
        return None if self._no_wrist else self._measured

    @property
    def intended_angle(self) -> float:
        """The intended FE angle [rad] at the last tick."""
        return self._q_int

    @property
    def cocontraction(self) -> float:
        """Co-contraction [drive units] at the last tick."""
        if not self._ready:
            return self.strategy.baseline_cocontraction
        return self.follower.cocontraction if self._following else self.policy.cocontraction

    def pending_drives(self) -> np.ndarray:
        """A copy of the drives (extensor, flexor), one row per tick, that the EMG has not
        consumed yet (all ticks from the start if ``read`` was never called), (n, 2)."""
        return self._drives[: self._n_drives].copy()

    def drain_mocap(self) -> list[tuple[float, float, float]]:
        """Motion-capture samples (t_s, fe_rad, urd_rad) since the last call."""
        if not self._ready:
            return []
        rows = self._mbuf[: self._n_m].tolist()
        self._n_m = 0
        return [(r[0], r[1], r[2]) for r in rows]

    def _sync_counters(self) -> None:
        """Bring the body's and the motion capture's counters back from ``cnt`` (after
        compiled reads), before Python steps or draws."""
        if self._in_kernel:
            cnt, body = self._cnt, self._body
            body.stepped(int(cnt[C_BODY_K]) - body.steps, int(cnt[C_BODY_ZI]))
            self._mocap_j, self._mocap_k = int(cnt[C_MOCAP_J]), int(cnt[C_MOCAP_K])
            self._mocap.index = int(cnt[C_MOCAP_I])
            self._in_kernel = False

    def _follow_tick(self, t: float, cue: tuple[float, float], instruction: str | None) -> None:
        """One tick following the acquisition cue (Python: not in the trial blocks)."""
        if not self._following:
            self.follower.reset(t, self._q_int)
            self._following = True
        f = self.follower
        f.observe(t, cue[0], cue[1], instruction)
        q, dq, _ = f.intent(t)
        qa, dqa, ddqa = f.intent(t, self._lead)
        self._q_int = q
        self._drives[self._n_drives] = self._body.step(
            qa, dqa, ddqa, q, dq, f.cocontraction, f.q_urd_rad
        )
        self._n_drives += 1

    def advance(self, now_s: float) -> None:
        """Step the participant through every tick at or before ``now_s``."""
        n_due = math.floor((now_s - self._t0) / self.dt_s + 1e-9) + 1
        if n_due <= self._k:
            return
        cursor, target, cue, instruction = _as_view(
            self._screen() if self._screen is not None else None
        )
        n = n_due - self._k  # room for n more ticks of drives and motion-capture rows
        self._drives = _room(self._drives, self._n_drives, n)
        self._mbuf = _room(self._mbuf, self._n_m, n)
        if cue is None:
            self._reach(n_due, cursor, target)
            return
        self._sync_counters()
        for k in range(self._k, n_due):
            if k >= self._mocap_k:  # a motion-capture sample of the state at this tick
                self._measure(self._t0 + k * self.dt_s)
                self._mocap_j += 1
                self._mocap_k = round(self._mocap_j / (self.participant.mocap_fs_hz * self.dt_s))
            self._follow_tick(self._t0 + k * self.dt_s, cue, instruction)
        self._k = n_due

    def _reach(self, n_due: int, cursor: float | None, target: float | None) -> None:
        """Ticks ``self._k .. n_due - 1`` of the reaching policy, motion capture and body
        in compiled calls (``_reach_kernel.reach_run``: one per read, plus one per new
        block of random numbers)."""
        p, body, mocap = self.policy, self._body, self._mocap
        if self._following:
            p.reset(self._t0 + self._k * self.dt_s, self._q_int)
            self._following = False
        V, cnt = self._V, self._cnt
        V[V_CURSOR], V[V_CURSOR_SHOWN] = (0.0, 0.0) if cursor is None else (cursor, 1.0)
        V[V_TARGET], V[V_TARGET_SHOWN] = (0.0, 0.0) if target is None else (target, 1.0)
        if not self._in_kernel:
            cnt[C_BODY_K], cnt[C_BODY_ZI] = body.steps, body.noise_row
            cnt[C_MOCAP_J], cnt[C_MOCAP_K] = self._mocap_j, self._mocap_k
            cnt[C_MOCAP_I] = mocap.index
            self._karr = body.kernel_arrays()  # Python's steps may have drawn a new block
            self._in_kernel = True
        cnt[C_REC] = self._n_drives
        k = self._k
        while k < n_due:
            S, ring, P, Z = self._karr
            done, status, n_mocap = reach_run(
                k, n_due - k, V, p.SP, p.PS, p.PI, p.ring, p.zbuf,
                S, ring, P, Z, mocap.noise, cnt, self._drives, self._mbuf[self._n_m :],
            )  # fmt: skip
            if n_mocap:
                self._n_m += n_mocap
                last = self._mbuf[self._n_m - 1]
                self._measured = (float(last[1]), float(last[2]))
            k += done
            if status == STATUS_DONE:
                break
            if status == STATUS_BODY_NOISE:  # where VirtualBody.step draws its next block
                body.stepped(int(cnt[C_BODY_K]) - body.steps, int(cnt[C_BODY_ZI]))
                body.refill_noise()
                cnt[C_BODY_ZI] = body.noise_row
                self._karr = body.kernel_arrays()
            elif status == STATUS_MOCAP_NOISE:  # where VirtualMocap.measure draws
                mocap.refill()
                cnt[C_MOCAP_I] = mocap.index
            elif status == STATUS_NORMALS:
                p.refill_normals()
            else:
                p.grow_history()
        self._n_drives = int(cnt[C_REC])
        self._q_int = p.intended
        self._k = n_due

    def _measure(self, t_s: float) -> None:
        fe, urd = self._mocap.measure(self._body.q, self._body.q_urd)
        self._measured = (fe, urd)
        row = self._mbuf[self._n_m]
        row[0], row[1], row[2] = t_s, fe, urd
        self._n_m += 1

    def read(self) -> EmgChunk:
        """EMG samples due up to ``clock()``, delivered in packets of ``packet_samples``
        (the Myo sends 2 samples per notification): a packet arrives when its last
        sample is due."""
        self._require_started()
        if self._state is not ConnectionState.STREAMING:
            return self._empty()
        now = float(self._clock())
        self.advance(now)
        try:
            t, x = self._emg.read(now, self._drives, self._n_drives)
        finally:  # the ticks it consumed, also when the drives were refused
            self._n_drives = self._emg.n_drives
        if not t.shape[0]:
            return self._empty_chunk
        return EmgChunk.trusted(t, x)
