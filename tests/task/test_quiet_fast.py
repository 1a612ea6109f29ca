"""``quiet_plan`` with the phases as module constants, the plan built as its tuple and
the order check over one slice: the same plans as the code it replaced (the reference
below: 5dd3f48's ``quiet_plan``, in behaviour), over seeded states of every phase and
step times in order, out of order, with a NaN or an infinity, starting before the last
step's time, of one step and of none."""

from __future__ import annotations

import math
import operator

import numpy as np

from server.task import Phase, ReachingConfig, ReachState, quiet_plan
from server.task._quiet import CONTACT_EPS_PX, QuietPlan, _fires


def reference_plan(state: ReachState, cfg: ReachingConfig, t_s: np.ndarray) -> QuietPlan | None:
    phase = state.phase
    if phase is Phase.REST:
        tol = cfg.start_tolerance_rad
        t_at = state.t_at_start_s
        if tol is None and t_at is None:
            return None
        window = (tol is not None, cfg.start_rad, 1.0, tol if tol is not None else 0.0)
        plan = (*window, t_at is not None, False, False)
    elif phase is Phase.REACHING or phase is Phase.IN_TARGET:
        limit = cfg.contact_distance_px + CONTACT_EPS_PX
        inside = phase is Phase.IN_TARGET
        plan = (True, state.target_rad, cfg.px_per_rad, limit, inside, True, state.field_on)
    else:
        return None
    n = len(t_s)
    if n:
        tl = t_s.tolist()
        first, last = tl[0], tl[-1]
        if (
            first >= state.t_last_s
            and math.isfinite(first)
            and math.isfinite(last)
            and (n == 1 or all(map(operator.le, tl[:-1], tl[1:])))
            and not _fires(state, cfg, last)
        ):
            return QuietPlan(n, *plan)
    fire = np.asarray(_fires(state, cfg, t_s), dtype=bool) | np.zeros(n, dtype=bool)
    fire |= ~np.isfinite(t_s)
    if n:
        fire[0] |= t_s[0] < state.t_last_s
        fire[1:] |= t_s[1:] < t_s[:-1]
    return QuietPlan(int(np.argmax(fire)) if fire.any() else n, *plan)


CONFIGS = (
    ReachingConfig(targets_rad=(0.3,), px_per_rad=114.6, dwell_s=0.4, timeout_s=2.5, rest_s=0.3,
                   start_tolerance_rad=0.05, start_hold_s=0.2, rest_max_s=1.0),
    ReachingConfig(targets_rad=(0.3,), px_per_rad=171.9, dwell_s=0.3, timeout_s=1.5, rest_s=0.2),
    ReachingConfig(targets_rad=(0.3,), px_per_rad=85.9, dwell_s=0.3, timeout_s=1.5, rest_s=0.2,
                   start_tolerance_rad=0.04, start_hold_s=0.1),
)  # fmt: skip


def _state(rng: np.random.Generator, phase: Phase, t0: float) -> ReachState:
    shown = None if phase is Phase.REST else t0 - float(rng.uniform(0.0, 2.0))
    return ReachState(
        phase=phase, trial=3, target_index=0, target_rad=0.3, t_last_s=t0,
        t_trial_start_s=t0 - float(rng.uniform(0.0, 1.5)),
        t_at_start_s=None if rng.random() < 0.3 else t0 - float(rng.uniform(0.0, 0.4)),
        t_shown_s=shown,
        t_entered_s=t0 - float(rng.uniform(0.0, 0.5)) if phase is Phase.IN_TARGET else None,
        field_on=bool(rng.random() < 0.5),
    )  # fmt: skip


def _times(rng: np.random.Generator, t0: float) -> np.ndarray:
    n = int(rng.choice([0, 1, 2, 16, 16, 16, 40]))
    t = t0 + 1e-3 * np.arange(1, n + 1)
    kind = rng.integers(0, 6)
    if n and kind == 1:
        t[rng.integers(0, n)] = rng.choice([math.nan, math.inf, -math.inf])
    elif n > 1 and kind == 2:
        t[rng.integers(1, n)] -= 5e-3  # a step back
    elif n and kind == 3:
        t -= 2e-3  # starts before the last step's time
    return t


def test_quiet_plan_equals_the_reference() -> None:
    rng = np.random.default_rng(4)
    phases = (Phase.REST, Phase.REACHING, Phase.IN_TARGET, Phase.IDLE, Phase.SUCCESS)
    counts = {"none": 0, "all": 0, "part": 0}
    for i in range(6000):
        cfg = CONFIGS[i % len(CONFIGS)]
        t0 = float(rng.uniform(0.0, 30.0))
        state = _state(rng, phases[int(rng.integers(0, len(phases)))], t0)
        t = _times(rng, t0)
        with np.errstate(invalid="ignore"):
            got, want = quiet_plan(state, cfg, t), reference_plan(state, cfg, t)
        assert got == want and type(got) is type(want), (i, state, t)
        if want is None:
            counts["none"] += 1
        else:
            counts["all" if want.n_steps == len(t) else "part"] += 1
    assert min(counts.values()) > 300, counts
