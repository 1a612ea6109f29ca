"""The reaching trial on hand-built cursor trajectories (DESIGN §3.9)."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

import pytest

from server.protocol import load_protocol
from server.task import (
    FieldOff,
    FieldOn,
    NearMiss,
    Phase,
    ReachEvent,
    ReachingConfig,
    ReachingTask,
    ReachState,
    Success,
    TargetEntered,
    TargetShown,
    TaskStateError,
    TaskTimeError,
    Timeout,
    TrialAborted,
    abort_trial,
    reaching_config,
    reaching_step,
    start_trial,
)

from .conftest import PROTOCOLS

PX_PER_DEG = 10.0
CONTACT_PX = 14.0  # paper: cursor radius 8 dp + target radius 6 dp, 1 px per dp
TARGET_DEG = 20.0
TARGET = math.radians(TARGET_DEG)
INSIDE = math.radians(TARGET_DEG + 0.5)  # 5 px from the target centre
OUTSIDE = 0.0  # the start, 200 px away


def config(**kw: float | None) -> ReachingConfig:
    base = {
        "targets_rad": (math.radians(-20.0), TARGET),
        "px_per_rad": PX_PER_DEG * 180.0 / math.pi,
        "cursor_radius_px": 8.0,
        "target_radius_px": 6.0,
        "dwell_s": 3.0,
        "timeout_s": 30.0,
        "rest_s": 0.0,
    }
    base.update(kw)
    return ReachingConfig(**base)  # type: ignore[arg-type]


def run(
    cfg: ReachingConfig,
    cursor: Callable[[float], float],
    t_end_s: float,
    dt_ms: int = 1,
    field: Callable[[float], bool] = lambda t: False,
) -> tuple[ReachState, list[ReachEvent]]:
    """Start trial 0 to target 1 at t = 0 and step every dt_ms until the trial ends."""
    state, events = start_trial(ReachState(), 0.0, 0, 1, cfg)
    k = 0
    while state.active and k * dt_ms <= t_end_s * 1000:
        t = k * dt_ms / 1000.0  # exact multiples of 1 ms, as a loop clock would give
        state, new = reaching_step(state, t, cursor(t), cfg, field(t))
        events += new
        k += 1
    return state, events


def piecewise(*spans: tuple[float, float]) -> Callable[[float], float]:
    """Cursor inside the target during each [enter, leave) span, at the start otherwise."""
    return lambda t: INSIDE if any(a <= t < b for a, b in spans) else OUTSIDE


def of(kind: type[ReachEvent], events: Iterable[ReachEvent]) -> list[ReachEvent]:
    return [e for e in events if isinstance(e, kind)]


def test_direct_success_at_exactly_three_seconds_of_dwell() -> None:
    state, events = run(config(), piecewise((1.0, 99.0)), 40.0)
    kinds = [e.kind for e in events]
    assert kinds == ["trial_start", "target_shown", "target_entered", "success"]
    entered, success = events[2], events[3]
    assert isinstance(entered, TargetEntered) and entered.t_s == 1.0
    assert isinstance(success, Success)
    # Held from t = 1.000 s: the 3-s dwell completes at 4.000 s, not at 3.999 s.
    assert success.t_s == 4.0
    assert success.elapsed_s == 4.0 and success.t_entered_s == 1.0
    assert success.near_misses == 0
    assert state.phase is Phase.SUCCESS and state.t_end_s == 4.0


def test_dwell_one_tick_short_is_not_success() -> None:
    # Inside for 2.999 s only, then out: one near miss, no success.
    state, events = run(config(timeout_s=10.0), piecewise((1.0, 3.999)), 20.0)
    (nm,) = of(NearMiss, events)
    assert isinstance(nm, NearMiss) and nm.dwell_s == pytest.approx(2.999, abs=1e-9)
    assert state.phase is Phase.TIMEOUT


def test_two_near_misses_then_success() -> None:
    state, events = run(config(), piecewise((1.0, 2.0), (3.0, 5.9), (7.0, 99.0)), 40.0)
    kinds = [e.kind for e in events]
    assert kinds == [
        "trial_start",
        "target_shown",
        "target_entered",
        "target_left",
        "dwell_reset",
        "near_miss",
        "target_entered",
        "target_left",
        "dwell_reset",
        "near_miss",
        "target_entered",
        "success",
    ]
    misses = of(NearMiss, events)
    assert [m.count for m in misses] == [1, 2]  # type: ignore[attr-defined]
    assert [m.dwell_s for m in misses] == pytest.approx([1.0, 2.9])  # type: ignore[attr-defined]
    success = of(Success, events)[0]
    assert isinstance(success, Success)
    assert success.t_s == 10.0 and success.near_misses == 2 and success.t_entered_s == 7.0
    assert state.entries == 3 and state.near_misses == 2


def test_timeout_at_thirty_seconds() -> None:
    state, events = run(config(), lambda t: OUTSIDE, 40.0)
    assert [e.kind for e in events] == ["trial_start", "target_shown", "timeout"]
    timeout = events[-1]
    assert isinstance(timeout, Timeout)
    assert timeout.t_s == 30.0 and timeout.elapsed_s == 30.0 and timeout.near_misses == 0
    assert state.phase is Phase.TIMEOUT


def test_timeout_while_inside_counts_a_near_miss() -> None:
    _, events = run(config(), piecewise((28.0, 99.0)), 40.0)
    assert [e.kind for e in events][-3:] == ["target_entered", "near_miss", "timeout"]
    nm = of(NearMiss, events)[0]
    assert isinstance(nm, NearMiss) and nm.at_timeout and nm.dwell_s == pytest.approx(2.0)
    assert events[-1].near_misses == 1  # type: ignore[attr-defined]


def test_dwell_completing_at_the_timeout_succeeds() -> None:
    _, events = run(config(), piecewise((27.0, 99.0)), 40.0)
    assert events[-1].kind == "success" and events[-1].t_s == 30.0


@pytest.mark.parametrize("px_per_deg", [10.0, 7.3, 23.1])
@pytest.mark.parametrize("target_deg", [20.0, -45.0, 3.7])
@pytest.mark.parametrize("side", [1.0, -1.0])
def test_in_target_at_the_exact_tangent_distance(
    px_per_deg: float, target_deg: float, side: float
) -> None:
    cfg = config(px_per_rad=px_per_deg * 180.0 / math.pi)
    target = math.radians(target_deg)

    def at_px(d_px: float) -> float:
        return math.radians(target_deg + side * d_px / px_per_deg)

    # Circles of radius 8 px and 6 px touch at a centre distance of 14 px: inside.
    assert cfg.in_target(at_px(CONTACT_PX), target)
    assert cfg.in_target(at_px(CONTACT_PX - 1e-6), target)
    assert not cfg.in_target(at_px(CONTACT_PX + 1e-6), target)
    assert cfg.distance_px(at_px(CONTACT_PX), target) == pytest.approx(CONTACT_PX, abs=1e-9)


def test_tangent_cursor_enters_the_target_in_a_trial() -> None:
    tangent = math.radians(TARGET_DEG - CONTACT_PX / PX_PER_DEG)
    state, events = run(config(), lambda t: tangent if t >= 1.0 else OUTSIDE, 40.0)
    assert of(TargetEntered, events)[0].t_s == 1.0
    assert state.phase is Phase.SUCCESS


def test_rest_waits_for_rest_time_and_start_hold() -> None:
    cfg = config(rest_s=2.0, start_tolerance_rad=math.radians(5.0), start_hold_s=0.5)
    # Away from the start until 2.2 s, then at the start: shown at 2.7 s.
    away = math.radians(-30.0)
    _, events = run(cfg, lambda t: away if t < 2.2 else 0.0, 40.0)
    shown = of(TargetShown, events)[0]
    assert isinstance(shown, TargetShown) and shown.t_s == pytest.approx(2.7) and shown.at_start
    # Timeout counts from the target's appearance.
    assert events[-1].kind == "timeout" and events[-1].t_s == pytest.approx(32.7)


def test_rest_max_forces_the_target() -> None:
    cfg = config(rest_s=1.0, start_tolerance_rad=math.radians(5.0), rest_max_s=4.0)
    _, events = run(cfg, lambda t: math.radians(-30.0), 40.0)
    shown = of(TargetShown, events)[0]
    assert isinstance(shown, TargetShown) and shown.t_s == 4.0 and not shown.at_start


def test_field_transitions_and_closing_at_trial_end() -> None:
    def field(t: float) -> bool:
        return 0.5 <= t < 0.8 or t >= 1.0  # off, on, off, on until the trial ends

    _, events = run(config(), piecewise((1.0, 99.0)), 40.0, field=field)
    fields = [(e.kind, e.t_s) for e in events if isinstance(e, FieldOn | FieldOff)]
    assert fields == [("field_on", 0.5), ("field_off", 0.8), ("field_on", 1.0), ("field_off", 4.0)]
    last = events[-1]
    assert isinstance(last, FieldOff) and last.trial_end
    assert events[-2].kind == "success"


def test_field_is_ignored_during_rest() -> None:
    cfg = config(rest_s=1.0)
    _, events = run(cfg, piecewise((2.0, 99.0)), 40.0, field=lambda t: t < 0.5)
    assert not any(isinstance(e, FieldOn | FieldOff) for e in events)


def test_abort_has_no_outcome_and_no_near_miss() -> None:
    cfg = config()
    s, _ = start_trial(ReachState(), 0.0, 3, 1, cfg)
    s, _ = reaching_step(s, 0.0, INSIDE, cfg, True)
    s, events = abort_trial(s, 1.0, "clinician")
    assert [e.kind for e in events] == ["trial_aborted", "field_off"]
    assert events[1].to_record()["cursor_rad"] is None  # JSON-safe, no NaN
    assert isinstance(events[0], TrialAborted) and events[0].trial == 3
    assert s.phase is Phase.ABORTED and s.near_misses == 0
    s2, none = abort_trial(s, 2.0, "again")
    assert none == [] and s2.phase is Phase.ABORTED


def test_commands_are_checked() -> None:
    cfg = config()
    s, _ = start_trial(ReachState(), 1.0, 0, 0, cfg)
    with pytest.raises(TaskStateError, match="still rest"):
        start_trial(s, 1.5, 1, 0, cfg)
    with pytest.raises(TaskTimeError, match="backwards"):
        reaching_step(s, 0.5, 0.0, cfg)
    with pytest.raises(TaskTimeError, match="finite"):
        reaching_step(s, math.nan, 0.0, cfg)
    with pytest.raises(ValueError, match="cursor_rad"):
        reaching_step(s, 2.0, math.inf, cfg)
    with pytest.raises(TaskStateError, match="out of range"):
        start_trial(ReachState(), 0.0, 0, 2, cfg)
    with pytest.raises(ValueError, match="dwell_s"):
        config(dwell_s=0.0)


def test_step_outside_a_trial_is_a_no_op() -> None:
    s, events = reaching_step(ReachState(), 1.0, 0.0, config())
    assert events == [] and s.phase is Phase.IDLE and s.t_last_s == 1.0


def test_state_is_frozen_and_inputs_unchanged() -> None:
    cfg = config()
    s0, _ = start_trial(ReachState(), 0.0, 0, 1, cfg)
    s1, _ = reaching_step(s0, 0.0, INSIDE, cfg)
    assert s0.phase is Phase.REST and s1.phase is Phase.IN_TARGET
    with pytest.raises(AttributeError):
        s1.phase = Phase.IDLE  # type: ignore[misc]
    assert s1.dwell_s(1.25) == 1.25 and s0.dwell_s(1.25) == 0.0


def test_wrapper_matches_pure_functions() -> None:
    cfg = config()
    task = ReachingTask(cfg)
    wrapped = task.start_trial(0.0, 0, 1)
    cursor = piecewise((1.0, 2.0), (3.0, 99.0))
    for k in range(7000):
        wrapped += task.step(k / 1000.0, cursor(k / 1000.0))
    _, pure = run(cfg, cursor, 7.0)
    assert wrapped == pure
    assert task.state.phase is Phase.SUCCESS


def test_event_records() -> None:
    _, events = run(config(), piecewise((1.0, 99.0)), 40.0)
    rec = events[-1].to_record()
    assert rec["kind"] == "success" and rec["t_s"] == 4.0 and rec["trial"] == 0


def test_config_from_the_paper_protocol() -> None:
    p = load_protocol(PROTOCOLS / "paper.toml")
    cfg = reaching_config(p)
    assert cfg.targets_rad == pytest.approx(tuple(math.radians(d) for d in p.targets_deg))
    assert cfg.contact_distance_px == 14.0
    # 1.4 deg (14 px at 10 px/deg) from the target centre is the tangent.
    t = cfg.targets_rad[0]
    assert cfg.in_target(t + math.radians(1.4), t)
    assert not cfg.in_target(t + math.radians(1.4001), t)
    assert (cfg.dwell_s, cfg.timeout_s) == (3.0, 30.0)


def test_the_per_step_copy_of_the_state_keeps_every_field() -> None:
    """reaching_step copies the state with its time by naming each field (the generic
    dataclasses.replace cost more than the step): a state with every field set apart
    from its default comes back equal but for t_last_s, whatever fields are added."""
    from dataclasses import fields, replace

    from server.task._reaching import _at

    values = {
        "phase": Phase.IN_TARGET,
        "trial": 7,
        "target_index": 2,
        "target_rad": 0.25,
        "t_last_s": 10.0,
        "t_trial_start_s": 3.0,
        "t_at_start_s": 3.5,
        "t_shown_s": 4.0,
        "t_entered_s": 9.0,
        "entries": 3,
        "near_misses": 2,
        "field_on": True,
        "t_end_s": 11.0,
    }
    assert [f.name for f in fields(ReachState)] == list(values)  # a new field: set it here
    s = ReachState(**values)
    assert _at(s, 10.5) == replace(s, t_last_s=10.5)
