"""``quiet_plan`` against ``reaching_step`` itself: a step the plan calls quiet gives no
event and only moves the clock (``quiet_advance``), over seeded trials of every kind of
rest (with and without a start tolerance or a forced end), entries and exits, dwell,
success, timeout and a field switching on and off."""

from __future__ import annotations

import math

import numpy as np
import pytest

from server.task import (
    Phase,
    ReachingConfig,
    ReachState,
    quiet_advance,
    quiet_plan,
    reaching_step,
    start_trial,
)

CONFIGS = {
    "tolerance": ReachingConfig(
        targets_rad=(0.3, -0.2), px_per_rad=2.0 * 180.0 / math.pi, dwell_s=0.4, timeout_s=2.5,
        rest_s=0.3, start_tolerance_rad=0.05, start_hold_s=0.2, rest_max_s=1.0,
    ),
    "no tolerance": ReachingConfig(
        targets_rad=(0.3, -0.2), px_per_rad=2.0 * 180.0 / math.pi, dwell_s=0.4, timeout_s=2.5,
        rest_s=0.3,
    ),
    "never forced": ReachingConfig(
        targets_rad=(0.3, -0.2), px_per_rad=3.0 * 180.0 / math.pi, dwell_s=0.3, timeout_s=1.5,
        rest_s=0.2, start_tolerance_rad=0.04, start_hold_s=0.1,
    ),
}  # fmt: skip


def _quiet(plan, cursor_rad: float, field_active: bool) -> bool:
    """Whether the plan's first step is quiet with this cursor and field (the kernel's
    stop rule, ``server.intent.stretch.stretch_stop``, written out)."""
    if plan is None or plan.n_steps == 0 or not math.isfinite(cursor_rad):
        return False
    if plan.window:
        inside = abs(cursor_rad - plan.centre_rad) * plan.scale <= plan.limit
        if inside != plan.inside:
            return False
    return not (plan.watch_field and field_active != plan.field_on)


@pytest.mark.parametrize("name", sorted(CONFIGS))
@pytest.mark.parametrize("seed", [0, 1])
def test_a_quiet_step_gives_no_event_and_moves_only_the_clock(name: str, seed: int) -> None:
    cfg = CONFIGS[name]
    rng = np.random.default_rng(seed)
    t = np.round(np.arange(1, 20_001) * 1e-3, 9)  # task times [s], 1 ms apart
    state, _ = start_trial(ReachState(), float(t[0]), 0, 0, cfg)
    j, trial, quiet, forced, outcomes = 1, 0, 0, 0, set()
    cursor, field, restless, far = 0.0, False, False, False
    goal = 0.0
    while j < len(t) - 1:
        if not state.active:  # the next trial, towards a random target
            outcomes.add(state.phase)
            trial += 1
            state, _ = start_trial(state, float(t[j]), trial, int(rng.integers(2)), cfg)
            # off the start: only a forced rest ends (a rest that is never forced never ends)
            restless = cfg.rest_max_s is not None and rng.random() < 0.4
            far = rng.random() < 0.3  # the cursor stays away: a timeout
            j += 1
            continue
        # The cursor: wanders about the start in the rest, then overshoots the target
        # about as often as it settles in it (entries, exits, dwell, timeouts).
        if state.phase is Phase.REST:
            goal = cfg.start_rad + rng.normal(0.1 if restless else 0.0, 0.03)
        elif far:
            goal = state.target_rad + 0.5
        elif rng.random() < 0.01:
            goal = state.target_rad + rng.choice([0.0, 0.0, 0.15, -0.15])
        cursor += 0.05 * (goal - cursor) + rng.normal(0.0, 0.002)
        if rng.random() < 0.005:
            field = not field
        plan = quiet_plan(state, cfg, t[j : j + 20])
        new, events = reaching_step(state, float(t[j]), cursor, cfg, field_active=field)
        forced += any(getattr(e, "at_start", True) is False for e in events)
        if _quiet(plan, cursor, field):
            quiet += 1
            assert events == [], (j, state, events)
            assert new == quiet_advance(state, float(t[j])), j
        state = new
        j += 1
    assert quiet > 0.8 * len(t)  # the plan finds nearly every quiet step
    assert {Phase.SUCCESS, Phase.TIMEOUT} <= outcomes, outcomes
    assert forced or cfg.rest_max_s is None


def test_a_time_the_task_refuses_is_never_quiet() -> None:
    cfg = CONFIGS["tolerance"]
    state, _ = start_trial(ReachState(), 1.0, 0, 0, cfg)
    state, _ = reaching_step(state, 1.001, 0.0, cfg)
    plan = quiet_plan(state, cfg, np.array([1.002, 1.003, 1.0025, 1.004]))
    assert plan is not None and plan.n_steps == 2  # the third goes back in time
    plan = quiet_plan(state, cfg, np.array([1.0005, 1.003]))
    assert plan is not None and plan.n_steps == 0  # before the last step's
    plan = quiet_plan(state, cfg, np.array([1.002, math.nan]))
    assert plan is not None and plan.n_steps == 1


def test_no_plan_without_an_active_trial_or_for_a_rest_that_starts_its_clock() -> None:
    assert quiet_plan(ReachState(), CONFIGS["tolerance"], np.array([1.0])) is None
    cfg = CONFIGS["no tolerance"]
    state, _ = start_trial(ReachState(), 1.0, 0, 0, cfg)
    assert quiet_plan(state, cfg, np.array([1.001])) is None  # sets t_at_start_s
    state, _ = reaching_step(state, 1.001, 0.3, cfg)
    plan = quiet_plan(state, cfg, np.array([1.002, 1.299, 1.3, 1.301]))
    assert plan is not None and not plan.window and plan.n_steps == 2  # rest_s 0.3 s
