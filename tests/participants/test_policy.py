"""The reaching policy (server.participants._policy), alone and with the virtual wrist."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from server.participants import (
    ADAPTS_IMPEDANCE,
    KEEPS_LOW,
    ReachingPolicy,
    VirtualParticipantSource,
    get_profile,
    make_individual,
)
from server.protocol import Protocol
from server.task import ReachingTask, make_schedule, reaching_config

CONTACT = math.radians(1.4)  # paper.toml: (8 + 6) dp at 10 px/deg


def _policy(strategy=KEEPS_LOW, seed: int = 0) -> ReachingPolicy:  # type: ignore[no-untyped-def]
    return ReachingPolicy(strategy, np.random.default_rng(seed), contact_rad=CONTACT)


def _run_perfect_plant(policy: ReachingPolicy, target_at: float, target: float, t_end: float):  # type: ignore[no-untyped-def]
    """Cursor = the policy's own intent (a plant without dynamics); 1 ms ticks."""
    trace = []
    for k in range(int(t_end * 1000) + 1):
        t = k * 0.001
        q = policy.intent(t)[0]
        policy.observe(t, q, target if t >= target_at else None)
        trace.append((t, q))
    return np.array(trace)


def test_nothing_happens_before_the_target_is_seen() -> None:
    s = KEEPS_LOW
    tr = _run_perfect_plant(_policy(), 1.0, math.radians(30), 2.5)
    t, q = tr[:, 0], tr[:, 1]
    still = t < 1.0 + s.visual_delay_s  # the target is not visible to it yet
    assert np.all(q[still] == 0.0)
    assert abs(q[-1] - math.radians(30)) < s.correction_fraction * CONTACT + 1e-9
    moved = t[np.argmax(np.abs(q) > 1e-6)]
    # visual delay + reaction time (0.10 +- 0.02 s, 5 sd margin)
    assert 1.0 + s.visual_delay_s <= moved <= 1.0 + s.visual_delay_s + s.reaction_s + 0.1


def test_same_screen_history_same_intent() -> None:
    a = _run_perfect_plant(_policy(seed=3), 0.5, 0.4, 2.0)
    b = _run_perfect_plant(_policy(seed=3), 0.5, 0.4, 2.0)
    c = _run_perfect_plant(_policy(seed=4), 0.5, 0.4, 2.0)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_endpoint_noise_grows_with_amplitude() -> None:
    """Signal-dependent noise: the sd of the primary submovement's endpoint scales with
    its amplitude (Harris & Wolpert 1998)."""
    sd = {}
    for amp_deg in (10.0, 40.0):
        ends = []
        for seed in range(200):
            p = _policy(seed=seed)
            target = math.radians(amp_deg)
            for k in range(400):
                t = k * 0.001
                p.observe(t, 0.0, target)
                if p.n_submovements:
                    break
            ends.append(p.submovement.target_rad / target)
        sd[amp_deg] = float(np.std(np.array(ends) * amp_deg))
    assert sd[40.0] > 2.5 * sd[10.0]
    # relative sd close to the strategy's 6 % (+ the absolute part), 200 draws: +-10 %
    assert sd[40.0] / 40.0 == pytest.approx(
        KEEPS_LOW.endpoint_noise * KEEPS_LOW.primary_gain, rel=0.2
    )


@pytest.mark.parametrize(("strategy", "rises"), [(ADAPTS_IMPEDANCE, True), (KEEPS_LOW, False)])
def test_impedance_adaptation_when_pushing_fails(strategy, rises: bool) -> None:  # type: ignore[no-untyped-def]
    """The cursor is stuck at 0 (e.g. a force holds it) while the target is at 20 deg."""
    p = _policy(strategy)
    base = strategy.baseline_cocontraction
    for k in range(6000):
        p.observe(k * 0.001, 0.0, math.radians(20))
    if rises:
        assert p.cocontraction > base + 0.2
        assert p.cocontraction <= strategy.max_cocontraction
        assert p.intent(6.0)[0] > math.radians(20)  # it kept pushing
    else:
        assert p.cocontraction == base
    for k in range(6000, 12000):  # target gone: relax
        p.observe(k * 0.001, 0.0, None)
    assert p.cocontraction == pytest.approx(base)


@pytest.mark.slow
def test_ideal_decoder_reaches_the_protocol_targets(paper: Protocol) -> None:
    """Cursor = the virtual wrist's true angle, the policy in the loop at 1 ms with the
    ReachingTask and the schedule of the paper protocol's free-space block, each of its
    4 targets 3 times (12 trials, 84 s simulated; the block's 40 trials took 3.4x that
    for more draws of the same per-trial behaviour).

    Issue 4 asks >= 95 % success; "plausible" near misses and times are taken as: mean
    near misses <= 1 per trial, none above 5, every success within 3.3-10 s of target
    onset (3 s of it is the dwell, at least 0.25 s visual delay + reaction, then the
    movement)."""
    cfg = reaching_config(paper)
    block = next(b for b in paper.blocks if b.kind == "free_space")
    order = make_schedule(paper.targets_deg, 3, block.order_seed, order=block.order)
    clock = [0.0]
    task = ReachingTask(cfg)
    src = VirtualParticipantSource(
        make_individual(get_profile("able"), 0),
        clock=lambda: clock[0],
        contact_rad=math.radians(paper.screen.contact_distance_deg),
    )
    cursor = [0.0]
    src.attach_screen(
        lambda: (cursor[0], task.state.target_rad if task.state.target_visible else None)
    )
    src.start()
    outcomes = []
    k = 0
    for trial, target in enumerate(order):
        task.start_trial(k * 0.001, trial, target)
        while task.state.active:
            k += 1
            clock[0] = k * 0.001
            src.read()
            cursor[0] = src.true_angle[0]
            for ev in task.step(clock[0], cursor[0]):
                if ev.kind in ("success", "timeout"):
                    outcomes.append((ev.kind, ev.elapsed_s, ev.near_misses))
    assert len(outcomes) == len(order) == 12
    ok = [o for o in outcomes if o[0] == "success"]
    # >= 95 %: of 12 trials that is every one (38 of the block's 40 allowed 2 misses).
    assert len(ok) >= math.ceil(0.95 * len(order))
    near = [o[2] for o in outcomes]
    assert np.mean(near) <= 1.0 and max(near) <= 5
    assert all(3.3 <= o[1] <= 10.0 for o in ok)


def _corrections_against(cursor_of_t, strategy, t_end_s: float = 6.0):  # type: ignore[no-untyped-def]
    """(start, end) times [s] of the submovements the policy plans when the screen shows a
    target at 20 deg from t = 0 and the cursor follows ``cursor_of_t`` (not the intent)."""
    p = ReachingPolicy(strategy, np.random.default_rng(1), contact_rad=CONTACT)
    subs = []
    for k in range(int(t_end_s * 1000)):
        t = k * 0.001
        n = p.n_submovements
        p.observe(t, cursor_of_t(t), math.radians(20))
        if p.n_submovements > n:
            subs.append((p.submovement.t0_s, p.submovement.t_end_s))
    return subs


def test_a_swinging_cursor_is_not_taken_for_a_settled_one() -> None:
    """A cursor oscillating around an offset (an underdamped decoder: 0.9 Hz, 8.6 deg) never
    settles, so after the primary submovement the policy waits the whole max_wait_s; its
    turning points, where the cursor's displacement over a short time is ~0, do not count
    as settled. A cursor that does stand still is corrected long before max_wait_s."""
    s = KEEPS_LOW.model_copy(update={"max_wait_s": 4.0})
    target, offset, amp = math.radians(20), 0.1, 0.15

    def swinging(t: float) -> float:
        return target + offset + amp * math.sin(2 * math.pi * 0.9 * t)

    subs = _corrections_against(swinging, s)
    assert len(subs) >= 2  # the primary, then (after max_wait_s) a correction
    for (_, end), (start, _) in itertools.pairwise(subs):
        assert start >= end + s.max_wait_s - 1e-9, f"corrected the swinging cursor at {start} s"

    still = _corrections_against(lambda t: target + offset, s)
    assert len(still) >= 2
    # refractory, then the settle window of a still cursor (+ one tick)
    assert still[1][0] <= still[0][1] + max(s.refractory_s, s.settle_window_s) + 0.002
