"""The compiled reaching policy and read (``_policy_kernel``, ``_policy_compiled``,
``_reach_kernel``) against the readable Python they replace, tick by tick, exactly.

The reference for the policy is :class:`ReachingPolicy` (kept as the readable model);
the reference for the source is ``ReferenceParticipant`` below: the per-tick loop of
``VirtualParticipantSource`` as it was before the compiled read (commit 1753aa1),
written out with the same parts (ReachingPolicy, CueFollower, VirtualBody.step,
VirtualMocap.measure)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from server.acquisition import SynthState, synthesize_emg_stream
from server.participants import (
    ADAPTS_IMPEDANCE,
    KEEPS_LOW,
    ReachingPolicy,
    ReachingStrategy,
    ScreenView,
    VirtualBody,
    VirtualParticipantSource,
    get_profile,
    make_individual,
    participant_rng,
)
from server.participants._individual import (
    STREAM_EMG,
    STREAM_FOLLOW,
    STREAM_MOCAP,
    STREAM_MOTOR,
    STREAM_POLICY,
    STREAM_PROPRIO,
    Individual,
)
from server.participants._live_follow import CueFollower
from server.participants._mocap import VirtualMocap
from server.participants._policy_compiled import CompiledPolicy

CONTACT = math.radians(1.4)  # paper.toml: (8 + 6) dp at 10 px/deg
Screen = tuple[float | None, float | None]


def test_a_block_of_normals_is_the_scalar_and_pair_draws_in_order() -> None:
    """What the compiled policy relies on: numpy's Generator fills an array element by
    element, so one block equals the reference's interleaved scalar and size-2 draws,
    and leaves the Generator in the same state after as many numbers."""
    a, b = np.random.default_rng(11), np.random.default_rng(11)
    drawn: list[float] = []
    for i in range(3000):
        drawn += [float(a.standard_normal())] if i % 3 else a.standard_normal(2).tolist()
    assert np.array_equal(np.array(drawn), b.standard_normal(len(drawn)))
    assert a.bit_generator.state == b.bit_generator.state


def _screen_history(t: float, cursor_of_t: float) -> Screen:
    """A screen with all the policy's cases: targets appear, change, vanish (goal = start),
    one beyond the limits, the cursor hidden for a while, a cursor held at 0 by a "force"
    while the target is far (impedance adaptation), then released."""
    if t < 0.3:
        return cursor_of_t, None
    if t < 2.5:
        return cursor_of_t, math.radians(20)
    if t < 3.0:
        return (None if t < 2.8 else cursor_of_t), math.radians(-15)  # hidden cursor
    if t < 5.5:
        return 0.0, math.radians(25)  # stuck: pushing fails
    if t < 6.0:
        return cursor_of_t, None  # no target: relax, goal = start
    if t < 7.5:
        return cursor_of_t, math.radians(80)  # beyond the intent's limits
    return cursor_of_t, math.radians(-5)


def _lagged_plant(history: list[float], k: int) -> float:
    """A cursor that follows the intent 40 ms late, with a 2 deg offset (a plant the
    policy must correct for)."""
    return history[max(0, k - 40)] + math.radians(2.0)


def _decisions(p: ReachingPolicy) -> tuple[float | None, float, bool]:
    return p._goal, p._t_ready, p._fresh


@pytest.mark.parametrize("strategy", [KEEPS_LOW, ADAPTS_IMPEDANCE], ids=lambda s: s.name)
@pytest.mark.parametrize("seed", [0, 7])
def test_compiled_policy_equals_the_reference_at_every_tick(
    strategy: ReachingStrategy, seed: int
) -> None:
    """Same screen history (new targets, hidden cursor, no target, a target beyond the
    limits, a stuck cursor with adaptation on) and the same Generator seed: at every
    1 ms tick the same intent at t and t + lead, co-contraction, submovement, count of
    submovements and decision state (goal, time ready, fresh goal), exactly. A reset
    at 6.5 s (as when the source leaves the cue follower); the compiled one starts
    with a history sized for 10 ms ticks, so it must grow it on the way."""
    kw = dict(contact_rad=CONTACT, limits_rad=(-0.9, 0.9), t0_s=0.0, q0_rad=0.0)
    ref = ReachingPolicy(strategy, np.random.default_rng(seed), **kw)  # type: ignore[arg-type]
    fast = CompiledPolicy(strategy, np.random.default_rng(seed), dt_s=0.01, **kw)  # type: ignore[arg-type]
    intents: list[float] = []
    lead = 0.03
    c_max = 0.0
    for k in range(9000):
        t = k * 0.001
        if k == 6500:
            ref.reset(t, intents[-1])
            fast.reset(t, intents[-1])
        cursor, target = _screen_history(t, _lagged_plant(intents, k) if intents else 0.0)
        ref.observe(t, cursor, target)
        fast.observe(t, cursor, target)
        assert fast.intent(t) == ref.intent(t), f"tick {k}"
        assert fast.intent(t + lead) == ref.intent(t + lead), f"tick {k}"
        assert fast.cocontraction == ref.cocontraction, f"tick {k}"
        assert fast.n_submovements == ref.n_submovements, f"tick {k}"
        assert fast.submovement == ref.submovement, f"tick {k}"
        assert fast.decisions() == _decisions(ref), f"tick {k}"
        intents.append(ref.intent(t)[0])
        c_max = max(c_max, ref.cocontraction)
    assert fast.ring.shape[0] > math.ceil(0.35 / 0.01) + 8  # it grew
    assert ref.n_submovements >= 8  # the history made it decide often
    if strategy.adapts_impedance:  # the stuck phase raised co-contraction
        assert c_max > strategy.baseline_cocontraction + 0.1


def _trace_with_nan(p: ReachingPolicy | CompiledPolicy, nan_at_s: float) -> list[object]:
    """Intents at every tick of a target at 0.35 rad and a cursor stuck at 0.3 rad that is
    NaN for 50 ms from ``nan_at_s``; ends with ("ValueError", tick) if planning refused
    (a NaN duration)."""
    out: list[object] = []
    for k in range(4000):
        t = k * 0.001
        cursor = math.nan if nan_at_s <= t < nan_at_s + 0.05 else 0.3
        try:
            p.observe(t, cursor, 0.35)
        except ValueError:
            return [*out, ("ValueError", k)]
        out.append((p.intent(t), p.cocontraction))
    return out


def test_a_nan_cursor_goes_the_same_way() -> None:
    """A cursor that is NaN for 50 ms (a decoder that blew up), at 60 places: the
    comparisons NaN makes (Python's max/min of the settle window start at its first
    value, so a NaN there makes the window "not settled"; the error tests) decide as in
    the reference, and where the reference refuses a NaN plan the compiled one refuses
    at the same tick. (Skipping NaN in the window's range made 9 of the 60 differ.)"""
    raised = 0
    for i in range(60):
        nan_at = 0.5 + i * 0.037
        ref = _trace_with_nan(ReachingPolicy(KEEPS_LOW, np.random.default_rng(0),
                                             contact_rad=CONTACT), nan_at)  # fmt: skip
        fast = _trace_with_nan(CompiledPolicy(KEEPS_LOW, np.random.default_rng(0),
                                              contact_rad=CONTACT), nan_at)  # fmt: skip
        assert fast == ref, f"NaN from {nan_at} s"
        raised += ref[-1][0] == "ValueError"  # type: ignore[index]
    assert 0 < raised < 60  # both outcomes were exercised


class ReferenceParticipant:
    """``VirtualParticipantSource``'s tick loop before the compiled read (1753aa1): the
    Python policy, the cue follower, the body one step at a time, the motion capture."""

    def __init__(
        self, ind: Individual, strategy: ReachingStrategy, contact_rad: float,
        t0_s: float, dt_s: float, start_rad: float,
    ) -> None:  # fmt: skip
        seed, prof = ind.seed, ind.profile
        self.ind, self.t0, self.dt_s, self.lead = ind, t0_s, dt_s, ind.feedforward_lead_s
        motor, proprio = (participant_rng(seed, prof, s) for s in (STREAM_MOTOR, STREAM_PROPRIO))
        self.body = VirtualBody(ind, motor, proprio, dt_s=dt_s, q0_rad=start_rad)
        lims = (0.95 * ind.extension_limit_rad, 0.95 * ind.flexion_limit_rad)
        pol_rng = participant_rng(seed, prof, STREAM_POLICY)
        self.policy = ReachingPolicy(strategy, pol_rng, contact_rad=contact_rad,
                                     start_rad=start_rad, limits_rad=lims, t0_s=t0_s,
                                     q0_rad=start_rad)  # fmt: skip
        self.follower = CueFollower(ind, participant_rng(seed, prof, STREAM_FOLLOW), t0_s)
        self.mocap = VirtualMocap(ind, participant_rng(seed, prof, STREAM_MOCAP))
        self.following, self.q_int, self.k = False, start_rad, 0
        self.mocap_j, self.mocap_k = 0, 0
        self.drives: list[tuple[float, float]] = []  # per tick since tick self.drive_k0
        self.drive_k0, self.emg_j = 0, 0
        self.emg_rng = participant_rng(seed, prof, STREAM_EMG)
        self.synth: SynthState | None = None
        self.mocap_out: list[tuple[float, float, float]] = []

    def _tick(self, t: float, view: ScreenView) -> None:
        if view.cue_rad is not None:
            if not self.following:
                self.follower.reset(t, self.q_int)
                self.following = True
            f = self.follower
            f.observe(t, view.cue_rad[0], view.cue_rad[1], view.instruction)
            q, dq, _ = f.intent(t)
            qa, dqa, ddqa = f.intent(t, self.lead)
            cc, urd = f.cocontraction, f.q_urd_rad
        else:
            p = self.policy
            if self.following:
                p.reset(t, self.q_int)
                self.following = False
            p.observe(t, view.cursor_rad, view.target_rad)
            q, dq, _ = p.intent(t)
            qa, dqa, ddqa = p.intent(t + self.lead)
            cc, urd = p.cocontraction, 0.0
        self.q_int = q
        self.drives.append(self.body.step(qa, dqa, ddqa, q, dq, cc, urd))

    def advance(self, now_s: float, view: ScreenView) -> None:
        n_due = math.floor((now_s - self.t0) / self.dt_s + 1e-9) + 1
        for k in range(self.k, n_due):
            if k >= self.mocap_k:
                fe, urd = self.mocap.measure(self.body.q, self.body.q_urd)
                self.mocap_out.append((self.t0 + k * self.dt_s, fe, urd))
                self.mocap_j += 1
                self.mocap_k = round(self.mocap_j / (self.ind.mocap_fs_hz * self.dt_s))
            self._tick(self.t0 + k * self.dt_s, view)
        self.k = max(self.k, n_due)

    def read(self, now: float, view: ScreenView) -> tuple[np.ndarray, np.ndarray]:
        """The EMG (t (n,), samples (n, 8)) of ``VirtualParticipantSource.read``."""
        self.advance(now, view)
        fs, ps = self.ind.emg.fs_hz, 2
        n_due = math.floor((now - self.t0) * fs + 1e-9) + 1
        n_new = ((n_due - self.emg_j) // ps) * ps
        if n_new <= 0:
            return np.zeros(0), np.zeros((0, 8))
        j = np.arange(self.emg_j, self.emg_j + n_new)
        self.emg_j += n_new
        ks = np.rint(j / (fs * self.dt_s)).astype(np.int64) - self.drive_k0
        ks = np.clip(ks, 0, len(self.drives) - 1)
        drives = np.asarray(self.drives)[ks]
        keep = int(ks[-1])
        self.drive_k0 += keep
        del self.drives[:keep]
        x, self.synth = synthesize_emg_stream(drives, self.ind.emg, self.emg_rng, self.synth)
        return self.t0 + j / fs, x

    @property
    def cocontraction(self) -> float:
        return self.follower.cocontraction if self.following else self.policy.cocontraction


def _view(t: float, true_q: float) -> ScreenView:
    """The screen of a session: a cue (acquisition) first, then reaching with the
    cursor = the wrist (ideal decoder), hidden for a while, new targets."""
    if t < 1.5:
        cue = math.radians(20) * math.sin(2 * math.pi * 0.5 * t)
        return ScreenView(cue_rad=(cue, 0.0), instruction="stiff")
    cursor, target = _screen_history(t - 1.5, true_q)
    return ScreenView(cursor_rad=cursor, target_rad=target)


@pytest.mark.parametrize(("profile", "strategy", "emg", "t0_s", "dt_s", "start_rad"), [
    ("able", ADAPTS_IMPEDANCE, False, 0.0, 0.001, 0.0),
    ("amputee", KEEPS_LOW, False, 0.0, 0.001, 0.0),
    ("able", KEEPS_LOW, True, 0.0, 0.001, 0.0),
    ("able", ADAPTS_IMPEDANCE, True, 12.3456, 0.002, 0.1),  # an engine's clock, 2 ms ticks
])  # fmt: skip
def test_source_equals_the_reference_loop_at_every_tick(
    profile: str, strategy: ReachingStrategy, emg: bool, t0_s: float, dt_s: float,
    start_rad: float,
) -> None:  # fmt: skip
    """The source's compiled read against the per-tick reference, reads of 1 to 40 ms
    (the screen sampled once per read, as the engine does), 11 s: 2 body noise blocks,
    a motion-capture block, a cue before and in the middle (the follower/policy switch).
    Equal drives at every tick, equal motion-capture samples, and after every read equal
    wrist, intent, co-contraction, policy decisions; with ``emg``, ``read`` itself: the
    same EMG chunks (times and samples) and the same ticks kept for the next read."""
    ind = make_individual(get_profile(profile), 4)
    clock = [t0_s]
    src = VirtualParticipantSource(ind, strategy=strategy, clock=lambda: clock[0], dt_s=dt_s,
                                   contact_rad=CONTACT, start_rad=start_rad)  # fmt: skip
    ref = ReferenceParticipant(ind, strategy, CONTACT, t0_s, dt_s, start_rad)
    src.attach_screen(lambda: view[0])
    src.start()
    rng = np.random.default_rng(3)
    k, n_reads = 0, 0
    mocap_src: list[tuple[float, float, float]] = []
    while k < 11_000:
        t = k * 0.001
        view = [_view(t, ref.body.q) if not 6.0 <= t < 6.3 else _view(0.5, 0.0)]
        k += int(rng.integers(1, 41))
        clock[0] = t0_s + k * 0.001
        if emg:
            chunk = src.read()
            t_ref, x_ref = ref.read(clock[0], view[0])
            assert np.array_equal(chunk.t_s, t_ref) and np.array_equal(chunk.samples, x_ref)
        else:
            src.advance(clock[0])
            ref.advance(clock[0], view[0])
        mocap_src += src.drain_mocap()
        n_reads += 1
        assert src.true_angle == (ref.body.q, ref.body.q_urd), f"read {n_reads}"
        assert src.intended_angle == ref.q_int
        assert src.cocontraction == ref.cocontraction
        if not ref.following:
            p = src.policy
            assert (p.n_submovements, p.submovement) == (
                ref.policy.n_submovements,
                ref.policy.submovement,
            )
            assert p.decisions() == _decisions(ref.policy)
    assert np.array_equal(src.pending_drives(), np.array(ref.drives))
    assert mocap_src == ref.mocap_out and len(mocap_src) > 1024
    assert ref.body.steps > 2 * 2048
    assert ref.policy.n_submovements >= 8
