"""Quiet steps of a reaching trial: where ``reaching_step`` would only move the clock.

For a fast loop (``server.runtime._trial_stretch``) that steps the controller in
compiled code and calls the task only where it matters. ``quiet_plan`` says, for an
active trial and the task times of the next steps, how many leading steps no time rule
fires at (timeout, dwell, rest, start hold, forced rest, or a time the task refuses),
and which cursor window and field state keep a step quiet. A step that is quiet by
time, whose cursor is finite and on the plan's side of the window and whose field
state is the plan's, gives no event, and the state ``reaching_step`` returns equals
``quiet_advance(state, t_s)`` (``tests/task/test_quiet.py`` checks this against
``reaching_step`` itself). The window is given as the task writes it, so that the
caller evaluates the same expression: inside = ``abs(cursor - centre) * scale <= limit``.

``quiet_rules`` is the same plan without the times, once per trial phase: the window
and the time rules as clauses for a compiled stretch to evaluate step by step
(``server.intent.stretch.time_stop``), each clause one of the task's comparisons with
its threshold computed as the task computes it; the stretch stops at the step
``quiet_plan`` gives as ``n_steps`` (``tests/task/test_quiet_rules.py``).
"""

from __future__ import annotations

import math
import operator
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ._reaching import Phase, ReachState, _at
from ._reaching_config import CONTACT_EPS_PX, TIME_EPS_S, ReachingConfig

__all__ = ["QuietPlan", "QuietRules", "quiet_advance", "quiet_plan", "quiet_rules"]

# The phases as module constants: an enum member read from its class costs about ten
# times a global's lookup, and the trial loop asks once per engine tick.
_REST, _REACHING, _IN_TARGET = Phase.REST, Phase.REACHING, Phase.IN_TARGET
_le = operator.le


class QuietPlan(NamedTuple):
    """How the next steps of an active trial stay quiet.

    ``n_steps``: leading steps at which no time rule fires (the step after them, if
    any, must go through ``reaching_step``). ``window``: whether a cursor window
    matters; inside = ``abs(cursor_rad - centre_rad) * scale <= limit`` (scale 1 and a
    limit in rad at the start, px/rad and px at the target); ``inside``: its value on
    quiet steps. ``watch_field``: whether the field's state matters; ``field_on``: its
    value (tau_ext != 0) on quiet steps.

    A named tuple (immutable, read by name): the trial loop makes one per engine tick,
    and a frozen dataclass's construction cost several times as much.
    """

    n_steps: int
    window: bool
    centre_rad: float
    scale: float
    limit: float
    inside: bool
    watch_field: bool
    field_on: bool


def quiet_plan(
    state: ReachState, config: ReachingConfig, t_s: NDArray[np.float64]
) -> QuietPlan | None:
    """The plan for the steps at task times ``t_s`` (n,) [s] from ``state``; None when
    the next step cannot be quiet whatever the cursor does (no active trial, or the
    rest's first step without a start tolerance, which sets ``t_at_start_s``)."""
    cfg = config
    plan = _window_of(state, cfg)
    if plan is None:
        return None
    n = len(t_s)
    # Every time rule is monotone in t (a constant subtracted, then compared): for times
    # in order from the last step's on, none fires before the last one if none fires
    # there. That is the common case and costs one comparison per rule, on Python
    # floats (``tolist``: the same values; a NaN fails the ordering's ``<=``, and with
    # finite ends and in order every time is finite).
    if n:
        tl = t_s.tolist()
        first, last = tl[0], tl[-1]
        if (
            first >= state.t_last_s
            and math.isfinite(first)
            and math.isfinite(last)
            and (n == 1 or all(map(_le, tl, tl[1:])))  # map stops at the shorter
            and not _fires(state, cfg, last)
        ):
            return _new_plan((n, *plan))
    fire = np.asarray(_fires(state, cfg, t_s), dtype=bool) | np.zeros(n, dtype=bool)
    # A time the task refuses (not finite, or before the last step's) is its to refuse.
    fire |= ~np.isfinite(t_s)
    if n:
        fire[0] |= t_s[0] < state.t_last_s
        fire[1:] |= t_s[1:] < t_s[:-1]
    return _new_plan((int(np.argmax(fire)) if fire.any() else n, *plan))


def _new_plan(fields: tuple[Any, ...]) -> QuietPlan:
    """``QuietPlan(*fields)`` without the generated ``__new__``'s argument binding (the
    same tuple: the fields are given in order, all of them)."""
    plan: QuietPlan = tuple.__new__(QuietPlan, fields)
    return plan


def _fires(state: ReachState, cfg: ReachingConfig, t_s: Any) -> Any:
    """Whether a time rule fires at task time(s) ``t_s`` (a float or an (n,) array),
    the cursor conditions unchanged: the rest's end (held at the start, or forced), the
    dwell's completion, the timeout. The task's own expressions, elementwise."""
    phase = state.phase
    if phase is _REST:
        tol = cfg.start_tolerance_rad
        t_at = state.t_at_start_s
        in_rest = t_s - state.t_trial_start_s
        fire = in_rest >= cfg.rest_s - TIME_EPS_S
        if tol is None:  # always held
            return fire
        held: Any = False if t_at is None else t_s - t_at >= cfg.start_hold_s - TIME_EPS_S
        if cfg.rest_max_s is not None:
            held = held | (in_rest >= cfg.rest_max_s - TIME_EPS_S)  # forced
        return fire & held
    assert state.t_shown_s is not None
    fire = t_s - state.t_shown_s >= cfg.timeout_s - TIME_EPS_S
    if phase is _IN_TARGET:
        assert state.t_entered_s is not None
        dwell = t_s - state.t_entered_s
        # ReachState.dwell_s's max(0, .), elementwise for an array
        dwell = np.maximum(0.0, dwell) if isinstance(dwell, np.ndarray) else max(0.0, dwell)
        fire = fire | (dwell >= cfg.dwell_s - TIME_EPS_S)
    return fire


class QuietRules(NamedTuple):
    """``QuietPlan`` without ``n_steps``, and the time rules of the phase as clauses.

    ``window``: ``QuietPlan``'s fields ``window`` .. ``field_on``, in its order.
    ``clauses``: (ref [s], thr [s], clamp, end) each, the comparison ``v >= thr`` with
    ``v = t - ref`` (``max(0.0, t - ref)`` when ``clamp``) at task time t; ``end``
    closes a group. A rule fires when every clause of a group holds (an "or" of
    "and"s); no clause: no time rule fires in this phase.
    """

    window: tuple[Any, ...]
    clauses: tuple[tuple[float, float, bool, bool], ...]


def quiet_rules(state: ReachState, config: ReachingConfig) -> QuietRules | None:
    """The phase's part of ``quiet_plan`` (None where it gives None) with ``_fires`` as
    clauses: the rest's end (``in_rest >= rest_s - eps`` and, with a start tolerance,
    held or forced), the timeout, the dwell's completion."""
    cfg = config
    window = _window_of(state, cfg)
    if window is None:
        return None
    clauses: tuple[tuple[float, float, bool, bool], ...]
    if state.phase is _REST:
        tol = cfg.start_tolerance_rad
        t_at = state.t_at_start_s
        t0 = state.t_trial_start_s
        rest = (t0, cfg.rest_s - TIME_EPS_S, False, tol is None)
        clauses = (rest,)
        if tol is not None:  # the rest ends held at the start, or forced
            clauses = ()
            if t_at is not None:
                clauses += ((*rest[:3], False), (t_at, cfg.start_hold_s - TIME_EPS_S, False, True))
            if cfg.rest_max_s is not None:
                clauses += ((*rest[:3], False), (t0, cfg.rest_max_s - TIME_EPS_S, False, True))
    else:  # the target is visible
        assert state.t_shown_s is not None
        clauses = ((state.t_shown_s, cfg.timeout_s - TIME_EPS_S, False, True),)
        if state.phase is _IN_TARGET:
            assert state.t_entered_s is not None
            clauses += ((state.t_entered_s, cfg.dwell_s - TIME_EPS_S, True, True),)
    return QuietRules(window, clauses)


def _window_of(state: ReachState, cfg: ReachingConfig) -> tuple[Any, ...] | None:
    """The plan's window fields (``QuietPlan``'s ``window`` .. ``field_on``) of
    ``state``; None when the next step cannot be quiet (see ``quiet_plan``)."""
    phase = state.phase
    if phase is _REST:
        tol = cfg.start_tolerance_rad
        t_at = state.t_at_start_s
        if tol is None and t_at is None:
            return None
        window = (tol is not None, cfg.start_rad, 1.0, tol if tol is not None else 0.0)
        return (*window, t_at is not None, False, False)
    if phase is _REACHING or phase is _IN_TARGET:
        limit = cfg.contact_distance_px + CONTACT_EPS_PX
        inside = phase is _IN_TARGET
        return (True, state.target_rad, cfg.px_per_rad, limit, inside, True, state.field_on)
    return None


def quiet_advance(state: ReachState, t_s: float) -> ReachState:
    """The state after quiet steps up to task time ``t_s`` [s]: only the clock moves."""
    return _at(state, t_s)
