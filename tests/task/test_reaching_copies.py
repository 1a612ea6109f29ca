"""The reaching step without its per-step copies gives what the copying code gave.

``_rest`` used to copy the state with ``dataclasses.replace`` on every step of the
rest; it now copies only when ``t_at_start_s`` changes. The reference below is the
function as it was before that change (commit 1b40ddc), kept here verbatim in
behaviour, and both run the same seeded cursor walks: every state and every event
must be equal at every step (floats compared exactly).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import server.task._reaching as reaching
from server.task import ReachingConfig, ReachState, reaching_step, start_trial
from server.task._events import ReachEvent, TargetShown
from server.task._reaching import Phase
from server.task._reaching_config import TIME_EPS_S

TARGET = math.radians(20.0)


def reference_rest(
    s: ReachState, t_s: float, cursor_rad: float, cfg: ReachingConfig, events: list[ReachEvent]
) -> ReachState:
    tol = cfg.start_tolerance_rad
    at_start = tol is None or abs(cursor_rad - cfg.start_rad) <= tol
    t_at = (s.t_at_start_s if s.t_at_start_s is not None else t_s) if at_start else None
    s = replace(s, t_at_start_s=t_at)
    in_rest = t_s - s.t_trial_start_s
    held = tol is None or (t_at is not None and t_s - t_at >= cfg.start_hold_s - TIME_EPS_S)
    forced = cfg.rest_max_s is not None and in_rest >= cfg.rest_max_s - TIME_EPS_S
    if in_rest >= cfg.rest_s - TIME_EPS_S and (held or forced):
        events.append(TargetShown(t_s, s.trial, s.target_index, s.target_rad, cursor_rad, held))
        s = replace(s, phase=Phase.REACHING, t_shown_s=t_s)
    return s


def _walk(seed: int, n: int) -> np.ndarray:
    """A cursor that wanders around the start, then heads to the target and dithers."""
    rng = np.random.default_rng(seed)
    # Around the start (0 rad): small jitter, and now and then a jump out of tolerance.
    jumps = rng.uniform(-0.05, 0.05, n // 3) * (rng.random(n // 3) < 0.004)
    head = rng.normal(0.0, 0.002, n // 3) + jumps
    ramp = np.linspace(head[-1], TARGET, n // 3)
    tail = TARGET + np.cumsum(rng.normal(0.0, 0.003, n - 2 * (n // 3)))
    return np.concatenate([head, ramp, tail])


def _run(cfg: ReachingConfig, cursor: np.ndarray, field_every: int) -> list[tuple]:
    state, events = start_trial(ReachState(), 0.0, 0, 1, cfg)
    out: list[tuple] = [(state, events)]
    for i, q in enumerate(cursor):
        t_s = (i + 1) * 1e-3
        if not state.active:
            state, events = start_trial(state, t_s, state.trial + 1, i % 2, cfg)
        else:
            field = (i // field_every) % 2 == 1
            state, events = reaching_step(state, t_s, float(q), cfg, field_active=field)
        out.append((state, events))
    return out


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize(
    "extra",
    [
        {"start_tolerance_rad": math.radians(1.0), "start_hold_s": 0.2, "rest_s": 0.5},
        {"start_tolerance_rad": math.radians(0.5), "start_hold_s": 0.3, "rest_max_s": 1.0},
        {"start_tolerance_rad": None, "rest_s": 0.3},
    ],
)
def test_same_states_and_events_as_the_copying_rest(
    seed: int, extra: dict, monkeypatch: pytest.MonkeyPatch
) -> None:
    cfg = ReachingConfig(
        targets_rad=(-TARGET, TARGET),
        px_per_rad=10.0 * 180.0 / math.pi,
        dwell_s=0.4,
        timeout_s=2.0,
        **extra,
    )
    cursor = _walk(seed, 9000)
    new = _run(cfg, cursor, field_every=700)
    monkeypatch.setattr(reaching, "_rest", reference_rest)
    ref = _run(cfg, cursor, field_every=700)
    assert len(new) == len(ref)
    for i, (a, b) in enumerate(zip(new, ref, strict=True)):
        assert a == b, f"step {i}: {a} != {b}"
    # The walks exercise the rest: held and left starts, shown targets, both outcomes.
    phases = {s.phase for s, _ in new}
    assert {Phase.REST, Phase.REACHING} <= phases
    assert any(s.t_at_start_s is not None for s, _ in new)


def test_at_is_replace_of_the_clock() -> None:
    """``_at`` copies slot by slot: equal to ``replace(s, t_last_s=t)`` field by field
    (every field set apart from its default), a new object, the original unchanged."""
    s = ReachState(Phase.IN_TARGET, 3, 1, 0.25, 5.0, 1.0, 1.25, 1.5, 4.5, 2, 1, True, None)
    for state in (s, replace(s, t_end_s=7.0, field_on=False), ReachState()):
        new = reaching._at(state, 6.5)
        assert new == replace(state, t_last_s=6.5) and new is not state
        for name in ReachState.__slots__:
            expected = 6.5 if name == "t_last_s" else getattr(state, name)
            assert getattr(new, name) is expected or getattr(new, name) == expected, name
        assert state.t_last_s != 6.5
        with pytest.raises(AttributeError):
            new.t_last_s = 1.0  # type: ignore[misc]
