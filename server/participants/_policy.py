"""The closed-loop reaching policy of a virtual participant (intermittent control).

It sees only the screen: the cursor (q_f as displayed) and the target, each
``visual_delay_s`` late. It moves its intended wrist angle in minimum-jerk
submovements (``_minjerk``): a primary one when a new target is seen (after a
reaction time), then corrections while the predicted error is larger than a
fraction of the on-screen contact distance, once the seen cursor has settled
(or the participant has waited long enough). The prediction uses an efference
copy: the seen cursor plus the part of its own intended motion that the
delayed picture cannot show yet,

    predicted cursor = cursor(t - d) + q_int(t) - q_int(t - d),

so it does not correct twice for one error (a Smith predictor, Miall et al. 1993).
Between submovements the intent holds still: holding the target is just not
correcting while the error is small. With no target shown the goal is the start
position. Co-contraction follows the strategy (``_strategy``). All randomness
comes from ``rng`` (drawn per decision), so the same screen history gives the
same intent.

This class is the readable model. The virtual participant source runs its compiled
twin (``_policy_kernel`` on array state, ``_policy_compiled``), which must make the same
decisions with the same arithmetic: a change here is a change there, and
``tests/participants/test_policy_kernel.py`` demands equality at every tick.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from ._minjerk import Submovement, hold, plan_submovement
from ._strategy import ReachingStrategy


class ReachingPolicy:
    """Intermittent minimum-jerk reaching with delayed vision (see the module docstring).

    ``contact_rad``: centre distance at which cursor and target circles touch
    (what the participant sees as "in"); ``start_rad``: rest position; ``limits_rad``:
    the intended angle stays inside (lo, hi).
    """

    def __init__(
        self,
        strategy: ReachingStrategy,
        rng: np.random.Generator,
        *,
        contact_rad: float,
        start_rad: float = 0.0,
        limits_rad: tuple[float, float] = (-1.2, 1.2),
        t0_s: float = 0.0,
        q0_rad: float = 0.0,
    ) -> None:
        if not contact_rad > 0:
            raise ValueError(f"contact_rad: must be > 0, got {contact_rad}")
        self.strategy = strategy
        self.contact_rad = float(contact_rad)
        self.start_rad = float(start_rad)
        self.limits_rad = (float(limits_rad[0]), float(limits_rad[1]))
        self._rng = rng
        self._pending: deque[tuple[float, float | None, float | None, float]] = deque()
        self._seen: deque[tuple[float, float | None, float | None, float]] = deque()
        self._sub: Submovement = hold(t0_s, q0_rad)
        self._goal: float | None = None
        self._t_ready = math.inf
        self._fresh = False  # a new goal not yet acted on
        self._c = strategy.baseline_cocontraction
        self._t_push = 0.0
        self._t_last: float | None = None
        self.n_submovements = 0

    # --- outputs -----------------------------------------------------------------------
    def intent(self, t_s: float) -> tuple[float, float, float]:
        """Intended (angle [rad], velocity [rad/s], acceleration [rad/s²]) at ``t_s`` (the
        plan as it stands; a future time gives the feedforward's look-ahead)."""
        return self._sub.at(t_s)

    @property
    def cocontraction(self) -> float:
        """Current co-contraction level [drive units]."""
        return self._c

    @property
    def submovement(self) -> Submovement:
        return self._sub

    def reset(self, t_s: float, q_rad: float) -> None:
        """Hold ``q_rad`` from ``t_s`` and forget the screen (e.g. after following a cue)."""
        self._sub = hold(t_s, q_rad)
        self._pending.clear()
        self._seen.clear()
        self._goal, self._t_ready, self._fresh = None, math.inf, False

    # --- perception and decisions ------------------------------------------------------
    def observe(self, t_s: float, cursor_rad: float | None, target_rad: float | None) -> None:
        """The screen at ``t_s`` (cursor None: not shown; target None: no target)."""
        s = self.strategy
        dt = 0.0 if self._t_last is None else max(0.0, t_s - self._t_last)
        self._t_last = t_s
        self._pending.append((t_s, cursor_rad, target_rad, self._sub.at(t_s)[0]))
        while self._pending and self._pending[0][0] <= t_s - s.visual_delay_s + 1e-12:
            self._seen.append(self._pending.popleft())
        if not self._seen:
            return
        while len(self._seen) > 2 and self._seen[1][0] <= self._seen[-1][0] - s.settle_window_s:
            self._seen.popleft()
        _, cursor, target, q_int_seen = self._seen[-1]
        if cursor is None:
            return
        goal = self.start_rad if target is None else target
        if goal != self._goal:
            self._goal, self._fresh = goal, True
            self._t_ready = t_s + max(
                0.0, s.reaction_s + s.reaction_sd_s * self._rng.standard_normal()
            )
        q_now, dq_now, ddq_now = self._sub.at(t_s)
        self._adapt(dt, goal, cursor, q_now, target is not None)
        if t_s < self._t_ready:
            return
        err = goal - (cursor + q_now - q_int_seen)
        tol = s.correction_fraction * self.contact_rad
        if self._fresh and abs(err) <= tol:
            self._fresh = False  # already there: nothing to do
            return
        if not self._fresh:
            if t_s < self._sub.t_end_s + s.refractory_s:
                return
            if abs(err) <= tol:
                return
            if not self._settled() and t_s < self._sub.t_end_s + s.max_wait_s:
                return
        self._plan(t_s, err, q_now, dq_now, ddq_now)

    def _settled(self) -> bool:
        """Whether the seen cursor has stayed still over the last ``settle_window_s``: its
        range there is at most ``settle_speed_rad_s * settle_window_s`` [rad].

        The range, not the displacement between the window's ends: a cursor swinging
        back and forth (an underdamped decoder) passes through turning points where that
        displacement is ~0, and correcting at an overshoot's peak is what a participant
        waiting for the cursor to settle does not do."""
        s = self.strategy
        t_first, t_last = self._seen[0][0], self._seen[-1][0]
        if t_last - t_first < s.settle_window_s - 1e-9:
            return False  # not seen for long enough to tell
        cursors = [c for _, c, _, _ in self._seen if c is not None]
        if len(cursors) < len(self._seen):
            return False  # the cursor was hidden within the window
        return max(cursors) - min(cursors) <= s.settle_speed_rad_s * s.settle_window_s

    def _plan(self, t_s: float, err: float, q: float, dq: float, ddq: float) -> None:
        s = self.strategy
        amp = err * (s.primary_gain if self._fresh else 1.0)
        z = self._rng.standard_normal(2)
        amp += (s.endpoint_noise * abs(amp) + s.endpoint_noise_rad) * float(z[0])
        dur = (s.duration_base_s + s.duration_per_rad_s * abs(amp)) * math.exp(
            s.duration_sd * float(z[1])
        )
        lo, hi = self.limits_rad
        end = min(max(q + amp, lo), hi)
        self._sub = plan_submovement(t_s, dur, q, dq, ddq, end)
        self._fresh = False
        self.n_submovements += 1

    def _adapt(self, dt: float, goal: float, cursor: float, q_now: float, shown: bool) -> None:
        s = self.strategy
        if not s.adapts_impedance:
            return
        towards = 1.0 if goal >= cursor else -1.0
        pushing = towards * (q_now - cursor) > s.push_rad
        if shown and abs(goal - cursor) > s.adapt_error_rad and pushing:
            self._t_push += dt
            if self._t_push >= s.adapt_after_s:
                self._c = min(s.max_cocontraction, self._c + s.adapt_rate_per_s * dt)
        else:
            self._t_push = 0.0
            if not shown:
                self._c = max(s.baseline_cocontraction, self._c - s.relax_rate_per_s * dt)
