"""The virtual participant as an EMG source: plugs into the runtime like an armband.

``read()`` advances the participant in ticks of ``dt_s`` up to ``clock()``: at
each tick it looks at the screen (``screen()``, called once per read), decides
(reaching policy, or cue follower while a cue is shown), steps its body, and
samples its wrist with the virtual motion capture; then it returns the raw EMG
samples due (``TickEmgSynth``: those of ``synthesize_emg_stream``, Myo-like). While
no cue is shown (the trial blocks) a read, its ticks and its EMG, is one compiled call
(``_reach_kernel.participant_read``) on the policy's array state (``_policy_compiled``),
with the numbers of the readable :class:`ReachingPolicy`; the cue follower steps in
Python (``_cue_ticks``); ``read_features`` adds the front end's feature step to that
call (``_fused_read``). The data depend only on the tick grid and what the screen
showed, never on how often ``read`` is called (beyond the screen being sampled).

The screen callable returns a :class:`ScreenView`, or a pair ``(cursor_rad,
target_rad)`` (either may be None); a pair, and a ScreenView without cue, are read
without ``as_view`` (the engine's trial screens, every tick of a block).
``true_angle`` is the wrist itself (an "ideal decoder"); ``measured_angle`` the latest
motion-capture sample (None for a profile whose angle source is the cue: there is no
wrist to measure); ``drain_mocap()`` returns the motion-capture samples since the last
call (the latest ``mocap_capacity``: the runtime never drains them, so the source must
not keep a session's worth).
"""

from __future__ import annotations

import math

import numpy as np

from server.acquisition import (
    Clock,
    ConnectionState,
    EmgChunk,
    EmgSource,
    TickEmgSynth,
    default_channel_names,
)

from . import _reach_kernel as rk
from ._body import VirtualBody
from ._cue_ticks import CueTicks
from ._fused_read import FEATURES_NOT_RUN, pack_read_state, read_features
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
from ._reach_kernel import V_MEAS_FE, V_MEAS_URD, participant_read
from ._read_status import ReadStatus
from ._screen import ScreenFn, ScreenView, as_view
from ._strategy import KEEPS_LOW, ReachingStrategy

PAPER_CONTACT_RAD = math.radians(1.4)  # (8 + 6) dp at 10 px/deg (protocols/paper.toml)
# Motion-capture samples kept for drain_mocap: about 41 s at the profiles' 100 Hz. The
# runtime reads only the latest (measured_angle) and never drains, so a session must not
# keep them all; a consumer that drains at least this often loses none.
MOCAP_CAPACITY = 4096
_NAN = math.nan
_STREAMING = ConnectionState.STREAMING


class VirtualParticipantSource(EmgSource, CueTicks, ReadStatus):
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
        mocap_capacity: int = MOCAP_CAPACITY,
    ) -> None:
        super().__init__(clock)
        if mocap_capacity < 1:
            raise ValueError(f"mocap_capacity: must be >= 1, got {mocap_capacity}")
        self.mocap_capacity = int(mocap_capacity)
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
        self._reached = False  # the intended angle is the compiled policy's (_run)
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
        # (ext, flex) per tick not yet consumed by the EMG: the first self._emg.n_drives
        self._drives = np.zeros((256, 2))
        self._mocap = VirtualMocap(ind, participant_rng(seed, prof, STREAM_MOCAP))
        self._mocap_j, self._mocap_k = 0, 0  # next motion-capture sample and its tick
        self._V = np.zeros(rk.N_V)  # the compiled read's scalars (_reach_kernel)
        self._V[rk.V_T0], self._V[rk.V_DT], self._V[rk.V_LEAD] = self._t0, self.dt_s, self._lead
        self._V[rk.V_MOCAP_FS_DT] = ind.mocap_fs_hz * self.dt_s
        self._V[rk.V_MOCAP_SD], self._V[rk.V_MOCAP_LEAK] = ind.mocap_noise_rad, ind.urd_leak
        self._cnt = np.zeros(rk.N_CNT, dtype=np.int64)
        # While _in_kernel, cnt holds the body's step and noise row, the motion capture's
        # samples taken, next tick and noise row (the compiled reads own them); Python's
        # copies are brought up to date before Python steps (_sync_counters).
        self._in_kernel = False
        # the motion-capture samples (t_s, fe_rad, urd_rad) not drained: a ring of the
        # latest mocap_capacity (cnt: first row, rows held, rows dropped)
        self._mring = np.zeros((self.mocap_capacity, 3))
        self._FA, self._IA = pack_read_state(self)  # the fused read's packed arrays
        self._karr = self._body.kernel_arrays()
        self._reached = False
        self._measured = None
        self._empty_chunk = EmgChunk.empty(self.n_channels)  # size 0: safe to share
        self._fused_fast: tuple[np.ndarray, ...] = ()  # the pipeline's, in _fused_args
        self._kernel_args()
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
        return self.policy.intended if self._reached else self._q_int

    @property
    def cocontraction(self) -> float:
        """Co-contraction [drive units] at the last tick."""
        if not self._ready:
            return self.strategy.baseline_cocontraction
        return self.follower.cocontraction if self._following else self.policy.cocontraction

    def pending_drives(self) -> np.ndarray:
        """A copy of the drives (extensor, flexor), one row per tick, that the EMG has not
        consumed yet (all ticks from the start if ``read`` was never called), (n, 2)."""
        return self._drives[: self._emg.n_drives].copy()

    def drain_mocap(self) -> list[tuple[float, float, float]]:
        """Motion-capture samples (t_s, fe_rad, urd_rad) since the last call: the latest
        ``mocap_capacity`` of them (older ones are dropped, see :attr:`mocap_dropped`)."""
        if not self._ready:
            return []
        cnt, ring = self._cnt, self._mring
        head, n = int(cnt[rk.C_RING_HEAD]), int(cnt[rk.C_RING_LEN])
        rows = ring[(head + np.arange(n)) % ring.shape[0]].tolist()
        cnt[rk.C_RING_HEAD], cnt[rk.C_RING_LEN] = 0, 0
        return [(r[0], r[1], r[2]) for r in rows]

    @property
    def mocap_dropped(self) -> int:
        """Motion-capture samples dropped undrained (the ring of ``mocap_capacity`` full)."""
        return int(self._cnt[rk.C_RING_DROP]) if self._ready else 0

    def _kernel_args(self) -> None:
        """``participant_read``'s arrays, taken again whenever one of them is replaced."""
        p = self.policy
        (S, bring, P, Z), e = self._karr, self._emg.kernel_args()
        self._args = (
            self._V, p.SP, p.PS, p.PI, p.ring, p.zbuf, S, bring, P, Z, self._mocap.noise,
            self._cnt, self._mring, self._drives, *e,
        )  # fmt: skip
        self._fargs = (self._FA, self._IA, p.ring, p.zbuf, Z, self._mocap.noise,
                       self._drives, *e[2:5], *e[8:])  # fmt: skip
        self._fused_args: tuple[np.ndarray, ...] | None = None  # read_features' (again)

    def _enter_kernel(self) -> None:
        """Hand the body's and the motion capture's counters to the compiled reads."""
        cnt, body = self._cnt, self._body
        cnt[rk.C_BODY_K], cnt[rk.C_BODY_ZI] = body.steps, body.noise_row
        cnt[rk.C_MOCAP_J], cnt[rk.C_MOCAP_K] = self._mocap_j, self._mocap_k
        cnt[rk.C_MOCAP_I] = self._mocap.index
        self._karr = body.kernel_arrays()  # Python's steps may have drawn a new block
        self._in_kernel = True
        self._kernel_args()

    def _sync_counters(self) -> None:
        """Bring the body's and the motion capture's counters back from ``cnt`` (after
        compiled reads), before Python steps or draws."""
        if self._in_kernel:
            cnt, body = self._cnt, self._body
            body.stepped(int(cnt[rk.C_BODY_K]) - body.steps, int(cnt[rk.C_BODY_ZI]))
            self._mocap_j, self._mocap_k = int(cnt[rk.C_MOCAP_J]), int(cnt[rk.C_MOCAP_K])
            self._mocap.index = int(cnt[rk.C_MOCAP_I])
            self._in_kernel = False

    def advance(self, now_s: float) -> None:
        """Step the participant through every tick at or before ``now_s`` (no EMG)."""
        self._run(now_s, False)

    def read(self) -> EmgChunk:
        """EMG samples due up to ``clock()``, delivered in packets of ``packet_samples``
        (the Myo sends 2 samples per notification): a packet arrives when its last
        sample is due."""
        if self._state is not ConnectionState.STREAMING:
            self._require_started()
            return self._empty()
        return self._run(float(self._clock()), True)

    def _run(self, now_s: float, emg: bool) -> EmgChunk:
        """The ticks due by ``now_s`` and (``emg``) the EMG samples due: while reaching,
        one compiled call (``participant_read``) for both."""
        n_due = math.floor((now_s - self._t0) / self.dt_s + 1e-9) + 1
        if n_due > self._k:
            cursor, target = self._look(n_due)
        elif not emg:
            return self._empty_chunk
        else:
            cursor = target = _NAN  # NaN: not shown
        emg_now_s = now_s if emg else _NAN
        try:
            r = participant_read(n_due, cursor, target, emg_now_s, *self._args)
            if r < 0:  # Python's part first: a refill, a larger buffer, the warm-up
                out = self._resolve(r, now_s, n_due, cursor, target, emg_now_s)
                if type(out) is not int:  # the EMG's numpy path
                    return EmgChunk.trusted(*out) if out[0].shape[0] else self._empty_chunk
                r = out
        except BaseException:
            self._k = int(self._cnt[rk.C_K])  # the ticks stepped before the error
            self._measured_from_kernel()
            raise
        if n_due > self._k:
            self._k = n_due
        if r & 1:  # a motion-capture sample was taken
            V = self._V
            self._measured = (float(V[V_MEAS_FE]), float(V[V_MEAS_URD]))
        if r < 2:
            return self._empty_chunk
        return EmgChunk.trusted(*self._emg.take(r >> 1))

    def read_features(self, fast: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray, int]:
        """``read()``'s samples ``(t (n,) [s], x (n, c))`` (trusted float64) and ``k``, what
        the pipeline's ``live_step`` on ``fast`` (``LivePipeline.fast_args``, under its lock)
        returned for them in the same compiled call (``_fused_read``): rows written (>= 0),
        or < 0 (refused, nothing touched, or not run: the caller processes ``(t, x)``)."""
        if self._state is not _STREAMING or not fast:
            chunk = self.read()
            return chunk.t_s, chunk.samples, FEATURES_NOT_RUN
        now_s = float(self._clock())
        n_due = math.floor((now_s - self._t0) / self.dt_s + 1e-9) + 1
        if n_due > self._k:
            cursor, target = self._look(n_due)  # may replace arrays (_kernel_args)
        else:
            cursor = target = _NAN
        args = self._fused_args  # this read's and the pipeline's arrays, joined once
        if args is None or self._fused_fast is not fast:
            args = self._fused_args = (*self._fargs, *fast)
            self._fused_fast = fast
        try:
            r, k = read_features(n_due, cursor, target, now_s, *args)
            if r < 0:  # as in _run; the samples then go through the pipeline's process
                out = self._resolve(r, now_s, n_due, cursor, target, now_s)
                if type(out) is not int:
                    return out[0], out[1], FEATURES_NOT_RUN
                r, k = out, FEATURES_NOT_RUN
        except BaseException:
            self._k = int(self._cnt[rk.C_K])
            self._measured_from_kernel()
            raise
        if n_due > self._k:
            self._k = n_due
        if r & 1:
            self._measured = (float(self._V[V_MEAS_FE]), float(self._V[V_MEAS_URD]))
        if r < 2:
            return self._empty_chunk.t_s, self._empty_chunk.samples, FEATURES_NOT_RUN
        t, x = self._emg.take(r >> 1)
        return t, x, k

    def _look(self, n_due: int) -> tuple[float, float]:
        """The screen at a read with new ticks: (cursor, target) [rad] for the compiled
        ticks (NaN: not shown); while a cue is shown its ticks stepped here, (NaN, NaN)."""
        cursor = target = _NAN
        v = self._screen() if self._screen is not None else None
        if type(v) is tuple:  # the engine's trial screens (_select.screen_of)
            (cur, tgt), cue = v, None
        elif type(v) is ScreenView and v.cue_rad is None:
            cur, tgt, cue = v.cursor_rad, v.target_rad, None
        else:
            cur, tgt, cue, instruction = as_view(v)
        if cue is not None:
            self._follow_cue(n_due, cue, instruction)
        else:
            if self._following:
                self.policy.reset(self._t0 + self._k * self.dt_s, self._q_int)
                self._following = False
            if not self._in_kernel:
                self._enter_kernel()
            self._reached = True
            if cur is not None:
                cursor = float(cur)
            if tgt is not None:
                target = float(tgt)
        return cursor, target

    def _measured_from_kernel(self) -> None:
        """The latest motion-capture sample as the compiled read left it."""
        V = self._V
        if V[rk.V_MEAS_SHOWN]:
            self._measured = (float(V[V_MEAS_FE]), float(V[V_MEAS_URD]))
