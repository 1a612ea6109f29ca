"""A thin stateful wrapper around the pure reaching functions."""

from __future__ import annotations

from ._events import ReachEvent
from ._quiet import quiet_advance
from ._reaching import ReachState, abort_trial, reaching_step, start_trial
from ._reaching_config import ReachingConfig


class ReachingTask:
    """Holds a :class:`ReachState` and forwards to the pure functions.

    Same semantics as :func:`reaching_step` and friends; useful in the loop and
    in tests. The state is always a frozen value (``task.state``).

    ``quiet_t_s``: the task time [s] of quiet steps (steps at which only the clock
    moves, ``server.task.quiet_rules``) not yet written into ``state``, or None. The
    trial loop's stretches set it instead of making one ``quiet_advance`` copy per
    engine tick; ``state`` then differs from the stepped state in ``t_last_s`` only,
    which only the pure functions read (the refused times): ``step``, ``start_trial``
    and ``abort`` (and ``settled``) write it in first, so every result is the same.
    """

    def __init__(self, config: ReachingConfig, state: ReachState | None = None):
        self.config = config
        self.state = state if state is not None else ReachState()
        self.quiet_t_s: float | None = None

    def settled(self) -> ReachState:
        """``state`` with the deferred quiet steps' clock (``quiet_advance``)."""
        t = self.quiet_t_s
        if t is not None:
            self.state = quiet_advance(self.state, t)
            self.quiet_t_s = None
        return self.state

    def start_trial(self, t_s: float, trial: int, target_index: int) -> list[ReachEvent]:
        self.state, events = start_trial(self.settled(), t_s, trial, target_index, self.config)
        return events

    def step(self, t_s: float, cursor_rad: float, field_active: bool = False) -> list[ReachEvent]:
        st = self.state if self.quiet_t_s is None else self.settled()
        self.state, events = reaching_step(st, t_s, cursor_rad, self.config, field_active)
        return events

    def abort(self, t_s: float, reason: str) -> list[ReachEvent]:
        self.state, events = abort_trial(self.settled(), t_s, reason)
        return events
