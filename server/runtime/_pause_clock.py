"""The reaching task's clock: session time without the pauses.

Pause means pause: while the clinician attends to the participant the task's time
stands still, so the dwell, the timeout and ``elapsed_s`` exclude the pauses. The
running trial's pauses (how many, how long) go into its row's measures.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["PauseClock"]


class PauseClock:
    """Session time minus the pauses (``task_t``), and the current trial's pauses."""

    def __init__(self) -> None:
        self.total_s = 0.0  # pauses so far [s]
        self.t0_s = math.nan  # when the current (or last) pause began [s]
        self.trial_pauses = 0
        self.trial_paused_s = 0.0

    def task_t(self, t_s: float) -> float:
        """The task's clock at session time ``t_s`` [s]."""
        return t_s - self.total_s

    def new_trial(self) -> None:
        self.trial_pauses, self.trial_paused_s = 0, 0.0

    def pause(self, t_s: float, trial_active: bool) -> None:
        self.t0_s = t_s
        if trial_active:
            self.trial_pauses += 1

    def resume(self, t_s: float, trial_active: bool) -> float:
        """End the pause at ``t_s``; returns its length [s]."""
        paused_s = t_s - self.t0_s
        self.total_s += paused_s
        if trial_active:
            self.trial_paused_s += paused_s
        return paused_s

    def close_attempt(self, t_s: float) -> None:
        """While paused, a trial attempt ends (aborted): the pause so far belongs to it."""
        self.trial_paused_s += t_s - self.t0_s
        self.total_s += t_s - self.t0_s
        self.t0_s = t_s

    def record(self) -> dict[str, Any]:
        """How often and how long the current trial was paused (its row's measures)."""
        return {"pauses": self.trial_pauses, "paused_s": self.trial_paused_s}
