"""The reaching trial as a pure state machine (DESIGN §3.9).

No clock and no I/O: every call takes the current time ``t_s`` (any monotonic
clock, seconds) and returns a new frozen state plus the events it produced.

Phases: IDLE -> REST -> REACHING <-> IN_TARGET -> SUCCESS | TIMEOUT (ABORTED
from any active phase). The transition table is in docs/task.md. In target
means the cursor and target circles intersect (no hysteresis: the paper has
none). Leaving before ``dwell_s`` resets the dwell and counts a near miss; a
trial that times out while inside counts that entry as a near miss too, so the
near misses of a trial always equal its entries minus one if it succeeded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import StrEnum

from ._errors import TaskStateError, TaskTimeError
from ._events import (
    DwellReset,
    FieldOff,
    FieldOn,
    NearMiss,
    ReachEvent,
    Success,
    TargetEntered,
    TargetLeft,
    TargetShown,
    Timeout,
    TrialAborted,
    TrialStart,
)
from ._reaching_config import TIME_EPS_S, ReachingConfig


class Phase(StrEnum):
    IDLE = "idle"
    REST = "rest"
    REACHING = "reaching"
    IN_TARGET = "in_target"
    SUCCESS = "success"
    TIMEOUT = "timeout"
    ABORTED = "aborted"


_ACTIVE = (Phase.REST, Phase.REACHING, Phase.IN_TARGET)
_TARGET_VISIBLE = (Phase.REACHING, Phase.IN_TARGET)


@dataclass(frozen=True, slots=True)
class ReachState:
    """State of one reaching trial; times in the caller's clock [s]."""

    phase: Phase = Phase.IDLE
    trial: int = -1
    target_index: int = -1
    target_rad: float = math.nan
    t_last_s: float = -math.inf
    t_trial_start_s: float = math.nan
    t_at_start_s: float | None = None  # since when the cursor is continuously at the start
    t_shown_s: float | None = None
    t_entered_s: float | None = None  # start of the current entry
    entries: int = 0
    near_misses: int = 0
    field_on: bool = False
    t_end_s: float | None = None

    @property
    def active(self) -> bool:
        """True from trial start until its outcome."""
        return self.phase in _ACTIVE

    @property
    def target_visible(self) -> bool:
        return self.phase in _TARGET_VISIBLE

    def dwell_s(self, t_s: float) -> float:
        """Dwell accumulated at ``t_s`` [s] (0 outside the target)."""
        if self.phase is not Phase.IN_TARGET or self.t_entered_s is None:
            return 0.0
        return max(0.0, t_s - self.t_entered_s)


Result = tuple[ReachState, list[ReachEvent]]


def _check_time(state: ReachState, t_s: float) -> None:
    if not math.isfinite(t_s):
        raise TaskTimeError(f"t_s must be finite, got {t_s}")
    if t_s < state.t_last_s:
        raise TaskTimeError(f"t_s went backwards: {t_s} < {state.t_last_s}")


def start_trial(
    state: ReachState, t_s: float, trial: int, target_index: int, config: ReachingConfig
) -> Result:
    """Start trial ``trial`` towards ``config.targets_rad[target_index]``: enter REST.

    The target appears on a later (or this) ``reaching_step`` once the rest
    conditions hold. Raises TaskStateError while a trial is active.
    """
    _check_time(state, t_s)
    if state.active:
        raise TaskStateError(f"trial {state.trial} is still {state.phase}; abort it first")
    if not 0 <= target_index < len(config.targets_rad):
        raise TaskStateError(
            f"target_index {target_index} out of range (0..{len(config.targets_rad) - 1})"
        )
    target_rad = config.targets_rad[target_index]
    new = ReachState(
        phase=Phase.REST,
        trial=trial,
        target_index=target_index,
        target_rad=target_rad,
        t_last_s=t_s,
        t_trial_start_s=t_s,
    )
    return new, [TrialStart(t_s, trial, target_index, target_rad)]


def abort_trial(state: ReachState, t_s: float, reason: str) -> Result:
    """Stop an active trial without outcome (no near miss counted). No-op when inactive."""
    _check_time(state, t_s)
    if not state.active:
        return replace(state, t_last_s=t_s), []
    events: list[ReachEvent] = [TrialAborted(t_s, state.trial, reason)]
    if state.field_on:
        events.append(FieldOff(t_s, state.trial, None, trial_end=True))
    return replace(state, phase=Phase.ABORTED, t_last_s=t_s, t_end_s=t_s, field_on=False), events


# The slots' own setters: a frozen dataclass's __init__ sets each field through
# object.__setattr__, which cost as much again as these direct calls.
(
    _set_phase,
    _set_trial,
    _set_target_index,
    _set_target_rad,
    _set_t_last_s,
    _set_t_trial_start_s,
    _set_t_at_start_s,
    _set_t_shown_s,
    _set_t_entered_s,
    _set_entries,
    _set_near_misses,
    _set_field_on,
    _set_t_end_s,
) = (getattr(ReachState, name).__set__ for name in ReachState.__slots__)
assert ReachState.__slots__ == tuple(f for f in ReachState.__dataclass_fields__)


def _at(s: ReachState, t_s: float) -> ReachState:
    """``s`` with ``t_last_s = t_s``, what ``replace(s, t_last_s=t_s)`` gives. Every step
    (1 kHz) or stretch makes one; the generic ``replace`` cost more than the step's own
    logic, so the copy is made slot by slot (``tests/task/test_reaching_copies.py``)."""
    new = object.__new__(ReachState)
    _set_phase(new, s.phase)
    _set_trial(new, s.trial)
    _set_target_index(new, s.target_index)
    _set_target_rad(new, s.target_rad)
    _set_t_last_s(new, t_s)
    _set_t_trial_start_s(new, s.t_trial_start_s)
    _set_t_at_start_s(new, s.t_at_start_s)
    _set_t_shown_s(new, s.t_shown_s)
    _set_t_entered_s(new, s.t_entered_s)
    _set_entries(new, s.entries)
    _set_near_misses(new, s.near_misses)
    _set_field_on(new, s.field_on)
    _set_t_end_s(new, s.t_end_s)
    return new


def reaching_step(
    state: ReachState,
    t_s: float,
    cursor_rad: float,
    config: ReachingConfig,
    field_active: bool = False,
) -> Result:
    """Advance the trial to time ``t_s`` with the cursor (q_f) at ``cursor_rad``.

    ``field_active`` tells whether the force field acts now; its transitions are
    reported as field_on / field_off while the target is visible, and an open
    field interval is closed when the trial ends. Outside a trial this is a no-op.
    """
    _check_time(state, t_s)
    if not math.isfinite(cursor_rad):
        raise ValueError(f"cursor_rad must be finite, got {cursor_rad}")
    state = _at(state, t_s)
    events: list[ReachEvent] = []
    if state.phase is Phase.REST:
        state = _rest(state, t_s, cursor_rad, config, events)
    if state.target_visible:
        state = _reach(state, t_s, cursor_rad, config, field_active, events)
    return state, events


def _rest(
    s: ReachState, t_s: float, cursor_rad: float, cfg: ReachingConfig, events: list[ReachEvent]
) -> ReachState:
    tol = cfg.start_tolerance_rad
    at_start = tol is None or abs(cursor_rad - cfg.start_rad) <= tol
    t_at = (s.t_at_start_s if s.t_at_start_s is not None else t_s) if at_start else None
    # Copied only when it changes: the rest lasts seconds at 1 kHz, and an unchanged
    # field gives an equal state (the copy was a tenth of the step's cost).
    if t_at != s.t_at_start_s:
        s = replace(s, t_at_start_s=t_at)
    in_rest = t_s - s.t_trial_start_s
    held = tol is None or (t_at is not None and t_s - t_at >= cfg.start_hold_s - TIME_EPS_S)
    forced = cfg.rest_max_s is not None and in_rest >= cfg.rest_max_s - TIME_EPS_S
    if in_rest >= cfg.rest_s - TIME_EPS_S and (held or forced):
        events.append(TargetShown(t_s, s.trial, s.target_index, s.target_rad, cursor_rad, held))
        s = replace(s, phase=Phase.REACHING, t_shown_s=t_s)
    return s


def _reach(
    s: ReachState,
    t_s: float,
    cursor_rad: float,
    cfg: ReachingConfig,
    field_active: bool,
    events: list[ReachEvent],
) -> ReachState:
    inside = cfg.in_target(cursor_rad, s.target_rad)
    if s.phase is Phase.REACHING and inside:
        s = replace(s, phase=Phase.IN_TARGET, t_entered_s=t_s, entries=s.entries + 1)
        events.append(TargetEntered(t_s, s.trial, s.entries, cursor_rad))
    elif s.phase is Phase.IN_TARGET and not inside:
        dwell = s.dwell_s(t_s)
        s = replace(s, phase=Phase.REACHING, t_entered_s=None, near_misses=s.near_misses + 1)
        events.append(TargetLeft(t_s, s.trial, s.entries, dwell, cursor_rad))
        events.append(DwellReset(t_s, s.trial, dwell))
        events.append(NearMiss(t_s, s.trial, s.near_misses, dwell, at_timeout=False))

    if field_active != s.field_on:
        s = replace(s, field_on=field_active)
        events.append(
            FieldOn(t_s, s.trial, cursor_rad)
            if field_active
            else FieldOff(t_s, s.trial, cursor_rad, trial_end=False)
        )

    assert s.t_shown_s is not None
    elapsed = t_s - s.t_shown_s
    # Success is checked first: a dwell completing exactly at the timeout succeeds.
    if s.phase is Phase.IN_TARGET and s.dwell_s(t_s) >= cfg.dwell_s - TIME_EPS_S:
        assert s.t_entered_s is not None
        events.append(Success(t_s, s.trial, s.target_index, elapsed, s.t_entered_s, s.near_misses))
        s = replace(s, phase=Phase.SUCCESS, t_end_s=t_s)
    elif elapsed >= cfg.timeout_s - TIME_EPS_S:
        if s.phase is Phase.IN_TARGET:
            dwell = s.dwell_s(t_s)
            s = replace(s, near_misses=s.near_misses + 1)
            events.append(NearMiss(t_s, s.trial, s.near_misses, dwell, at_timeout=True))
        events.append(Timeout(t_s, s.trial, s.target_index, elapsed, s.near_misses))
        s = replace(s, phase=Phase.TIMEOUT, t_end_s=t_s)
    if not s.active and s.field_on:
        events.append(FieldOff(t_s, s.trial, cursor_rad, trial_end=True))
        s = replace(s, field_on=False)
    return s
