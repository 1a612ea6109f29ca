"""``quiet_rules`` (once per trial phase) with the stretch's compiled time rule
(``server.intent.stretch.time_stop``, run here as plain Python) against ``quiet_plan``,
the per-tick plan it replaces in the trial loop: the same window and field state, and
the first step the task must see (a time rule firing, a refused time) is the plan's
``n_steps``, over the seeded states and step times of ``test_quiet_fast`` (every phase;
times in and out of order, NaN and infinities, before the last step's time), at task
times with and without a pause subtracted."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numba import njit

from server.intent import stretch as sx
from server.task import Phase, ReachingConfig, quiet_plan, quiet_rules
from tests.task.test_quiet_fast import CONFIGS, _state, _times

# The second config without a forced rest, the first with neither hold nor forced rest
# (a tolerance whose rest never ends by time), and one where the dwell threshold is
# below zero, which only the clamped clause gets right (max(0, t - t_entered)).
EXTRA = (
    ReachingConfig(targets_rad=(0.3,), px_per_rad=114.6, dwell_s=0.4, timeout_s=2.5,
                   rest_s=0.3, start_tolerance_rad=0.05, start_hold_s=0.2),
    ReachingConfig(targets_rad=(0.3,), px_per_rad=114.6, dwell_s=1e-10, timeout_s=2.5),
)  # fmt: skip


def _watch(rules: object, t_last_s: float) -> np.ndarray:
    """The watch vector as the trial loop writes it (``_trial_stretch._plan``)."""
    w = np.zeros(sx.N_WATCH)
    w[sx.W_TASK] = 1.0
    w[sx.W_T_LAST] = t_last_s
    clauses = rules.clauses  # type: ignore[attr-defined]
    w[sx.W_N_CLAUSES] = len(clauses)
    for k, clause in enumerate(clauses):
        o = sx.W_CLAUSES + sx.CLAUSE_SIZE * k
        w[o : o + sx.CLAUSE_SIZE] = clause
    return w


@pytest.mark.parametrize("py_func", [True, False], ids=["python", "compiled"])
def test_quiet_rules_stop_where_quiet_plan_ends(py_func: bool) -> None:
    # register_jitable leaves the Python function; compiled, as the stretches inline it
    stop = sx.time_stop if py_func else njit(sx.time_stop)
    rng = np.random.default_rng(11)
    phases = (Phase.REST, Phase.REACHING, Phase.IN_TARGET, Phase.IDLE, Phase.SUCCESS)
    configs = (*CONFIGS, *EXTRA)
    counts = {"none": 0, "all": 0, "part": 0}
    for i in range(6000 if py_func else 1500):
        cfg = configs[i % len(configs)]
        t0 = float(rng.uniform(0.0, 30.0))
        state = _state(rng, phases[int(rng.integers(0, len(phases)))], t0)
        t = _times(rng, t0)
        with np.errstate(invalid="ignore"):
            plan = quiet_plan(state, cfg, t)
        rules = quiet_rules(state, cfg)
        if plan is None:
            assert rules is None, (i, state)
            counts["none"] += 1
            continue
        assert rules is not None and rules.window == tuple(plan[1:]), (i, state)
        w = _watch(rules, state.t_last_s)
        prev, first = w[sx.W_T_LAST], len(t)
        for j, tt in enumerate(t.tolist()):
            if stop(tt, prev, w):
                first = j
                break
            prev = tt
        assert first == plan.n_steps, (i, state, t, rules)
        counts["all" if first == len(t) else "part"] += 1
    assert min(counts.values()) > (300 if py_func else 60), counts


def test_the_dwell_clause_is_clamped_as_the_task_clamps_it() -> None:
    """An entry time after the step's (a state no loop makes, but the rule is the
    task's): ``max(0, t - t_entered) >= dwell_s - eps`` with a threshold below zero
    fires at once, the unclamped difference would not."""
    cfg = EXTRA[1]
    t0 = 5.0
    state = replace(
        _state(np.random.default_rng(0), Phase.IN_TARGET, t0),
        t_entered_s=t0 + 0.5,
        t_shown_s=t0 - 0.1,
    )
    t = t0 + 1e-3 * np.arange(1, 17)
    plan, rules = quiet_plan(state, cfg, t), quiet_rules(state, cfg)
    assert plan is not None and plan.n_steps == 0
    assert rules is not None
    w = _watch(rules, state.t_last_s)
    assert sx.time_stop(float(t[0]), state.t_last_s, w)
    assert njit(sx.time_stop)(float(t[0]), state.t_last_s, w)
