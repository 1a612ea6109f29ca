"""The reaching policy's state in arrays, for the compiled read (``_reach_kernel``).

:class:`CompiledPolicy` has the interface of :class:`ReachingPolicy` (``observe``,
``intent``, ``cocontraction``, ``submovement``, ``n_submovements``, ``reset``) and
gives the same numbers; its state lives in the arrays of ``_policy_kernel`` so that
:func:`~server.participants._reach_kernel.reach_run` can step it with the body over
a whole read. It also owns the two things the kernel cannot do: drawing the policy's
normal numbers (in blocks of ``block`` from its Generator, consumed in order: the
same numbers as the reference's scalar and size-2 draws, the Generator only being
ahead by the unused rest of a block, which nothing else reads) and growing the
screen history when a caller observes more often than ``dt_s`` (the capacity covers
the visual delay and the settle window at one observation per ``dt_s``).
"""

from __future__ import annotations

import math

import numpy as np

from ._minjerk import Submovement
from ._policy_kernel import (
    MAX_DRAWS_PER_TICK,
    N_PI,
    N_PS,
    N_RING,
    PI_FRESH,
    PI_HAS_GOAL,
    PI_HEAD,
    PI_MID,
    PI_N_SUB,
    PI_TAIL,
    PI_ZI,
    PI_ZN,
    PS_C,
    PS_C0,
    PS_DUR,
    PS_GOAL,
    PS_Q_INT,
    PS_T0,
    PS_T_READY,
    PS_TARGET,
    policy_init,
    policy_reset,
    strategy_params,
    sub_at,
)
from ._reach_kernel import observe_jit
from ._strategy import ReachingStrategy

NORMAL_BLOCK = 64  # normals per draw; a trial uses about a dozen


class CompiledPolicy:
    """:class:`ReachingPolicy` on arrays (same arguments; ``dt_s`` [s] sizes the screen
    history for one observation per ``dt_s``, and it grows if observed more often)."""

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
        dt_s: float = 0.001,
        block: int = NORMAL_BLOCK,
    ) -> None:
        if not contact_rad > 0:
            raise ValueError(f"contact_rad: must be > 0, got {contact_rad}")
        if block < MAX_DRAWS_PER_TICK:
            raise ValueError(f"block: must be >= {MAX_DRAWS_PER_TICK}, got {block}")
        self.strategy = strategy
        self.contact_rad = float(contact_rad)
        self.start_rad = float(start_rad)
        self.limits_rad = (float(limits_rad[0]), float(limits_rad[1]))
        self.SP = strategy_params(strategy, self.contact_rad, self.start_rad, self.limits_rad)
        self.PS = np.zeros(N_PS)
        self.PI = np.zeros(N_PI, dtype=np.int64)
        policy_init(self.PS, self.PI, self.SP, float(t0_s), float(q0_rad))
        window_s = strategy.visual_delay_s + strategy.settle_window_s
        self.ring = np.zeros((math.ceil(window_s / dt_s) + 8, N_RING))
        self.zbuf = np.zeros(0)
        self._rng = rng
        self._block = int(block)

    # --- what the kernel cannot do ------------------------------------------------------
    def refill_normals(self) -> None:
        """Append a block of the Generator's normals behind the unread ones."""
        PI = self.PI
        rest = self.zbuf[PI[PI_ZI] : PI[PI_ZN]]
        self.zbuf = np.concatenate([rest, self._rng.standard_normal(self._block)])
        PI[PI_ZI], PI[PI_ZN] = 0, self.zbuf.shape[0]

    def grow_history(self) -> None:
        """Double the screen history's capacity, keeping its rows in order."""
        PI, old = self.PI, self.ring
        head, n = int(PI[PI_HEAD]), int(PI[PI_TAIL] - PI[PI_HEAD])
        new = np.zeros((2 * old.shape[0], N_RING))
        new[:n] = old[(head + np.arange(n)) % old.shape[0]]
        self.ring = new
        PI[PI_MID] -= head
        PI[PI_HEAD], PI[PI_TAIL] = 0, n

    def ensure_room(self) -> None:
        """Make sure one observation has a free history row and its random numbers."""
        if self.PI[PI_ZN] - self.PI[PI_ZI] < MAX_DRAWS_PER_TICK:
            self.refill_normals()
        if self.PI[PI_TAIL] - self.PI[PI_HEAD] >= self.ring.shape[0]:
            self.grow_history()

    # --- the ReachingPolicy interface ----------------------------------------------------
    def observe(self, t_s: float, cursor_rad: float | None, target_rad: float | None) -> None:
        """The screen at ``t_s`` (cursor None: not shown; target None: no target)."""
        self.ensure_room()
        cursor = 0.0 if cursor_rad is None else float(cursor_rad)
        target = 0.0 if target_rad is None else float(target_rad)
        observe_jit(self.SP, self.PS, self.PI, self.ring, self.zbuf, float(t_s),
                    cursor, cursor_rad is not None, target, target_rad is not None)  # fmt: skip

    def intent(self, t_s: float) -> tuple[float, float, float]:
        """Intended (angle [rad], velocity [rad/s], acceleration [rad/s²]) at ``t_s``."""
        q, dq, ddq = sub_at(self.PS, float(t_s))
        return float(q), float(dq), float(ddq)

    def reset(self, t_s: float, q_rad: float) -> None:
        """Hold ``q_rad`` from ``t_s`` and forget the screen."""
        policy_reset(self.PS, self.PI, float(t_s), float(q_rad))

    @property
    def intended(self) -> float:
        """The intended angle [rad] at the last tick the compiled read stepped."""
        return float(self.PS[PS_Q_INT])

    @property
    def cocontraction(self) -> float:
        """Current co-contraction level [drive units]."""
        return float(self.PS[PS_C])

    @property
    def submovement(self) -> Submovement:
        PS = self.PS
        c = tuple(float(x) for x in PS[PS_C0 : PS_C0 + 6])
        return Submovement(float(PS[PS_T0]), float(PS[PS_DUR]), c, float(PS[PS_TARGET]))  # type: ignore[arg-type]

    @property
    def n_submovements(self) -> int:
        return int(self.PI[PI_N_SUB])

    def decisions(self) -> tuple[float | None, float, bool]:
        """(goal [rad] or None, time ready [s], fresh goal not yet acted on): the state of
        the decision rules (the reference's ``_goal``, ``_t_ready``, ``_fresh``)."""
        PS, PI = self.PS, self.PI
        goal = float(PS[PS_GOAL]) if PI[PI_HAS_GOAL] else None
        return goal, float(PS[PS_T_READY]), bool(PI[PI_FRESH])
