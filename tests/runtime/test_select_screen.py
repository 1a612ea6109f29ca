"""``screen_of`` (what the virtual participant is shown) against the readable ScreenFn
it replaces, ``ScreenView(*session.screen)``: the same reading of every kind of
screen, and a participant shown either gives the same EMG, wrist and mocap."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np

from server.participants import (
    ScreenView,
    VirtualParticipantSource,
    get_profile,
    make_individual,
)
from server.participants._screen import as_view
from server.runtime._select import screen_of

# One of each screen the activities give (server/runtime/_act_*.py ``screen``).
SCREENS: list[Any] = [
    (None, None, None, None),  # BLANK_SCREEN
    (0.05, math.radians(20), None, None),  # a trial: cursor and target
    (-0.02, None, None, None),  # a trial with the target hidden
    (None, None, None, "Relax, then reach the targets"),  # a block's instructions
    (None, None, (0.3, 0.0), "stiff"),  # acquisition: a running cue
    (None, None, (0.0, 0.0), None),  # acquisition between cues
]


def _reference(session: Any) -> Any:
    """The readable ScreenFn: a ScreenView of the session's four fields, always."""
    return lambda: ScreenView(*session.screen)


def test_every_screen_reads_as_its_screen_view() -> None:
    session = SimpleNamespace(screen=SCREENS[0])
    fast, ref = screen_of(session), _reference(session)
    for screen in SCREENS:
        session.screen = screen
        assert as_view(fast()) == as_view(ref()) == screen


class _Clock:
    def __init__(self) -> None:
        self.t_s = 0.0

    def __call__(self) -> float:
        return self.t_s


def _run(make_fn: Any, plan: list[Any]) -> tuple[Any, ...]:
    """A participant shown ``plan[i]`` from ms 20 i on, read every 16 ms for 6 s."""
    session = SimpleNamespace(screen=plan[0])
    clock = _Clock()
    src = VirtualParticipantSource(
        make_individual(get_profile("able"), 3), make_fn(session), clock=clock
    )
    src.start()
    ts, xs, angles = [], [], []
    for k in range(1, 376):
        clock.t_s = k * 0.016
        session.screen = plan[min(k * 16 // 20, len(plan) - 1)]
        chunk = src.read()
        ts.append(chunk.t_s)
        xs.append(chunk.samples)
        angles.append(src.true_angle)
    return np.concatenate(ts), np.concatenate(xs), angles, src.drain_mocap()


def test_a_participant_sees_the_same_either_way() -> None:
    rng = np.random.default_rng(5)
    # Trial screens with a moving cursor and changing targets, then instructions, a cue
    # and trials again: every branch of the participant's screen reading.
    plan: list[Any] = []
    for i in range(300):
        target = (0.35, -0.3, None)[(i // 60) % 3]
        plan.append((float(rng.normal(0.0, 0.1)), target, None, None))
    plan += [(None, None, None, "Relax")] * 20 + [(None, None, (0.3, 0.0), "stiff")] * 40
    plan += [(0.0, 0.2, None, None)] * 40
    t_a, x_a, q_a, m_a = _run(screen_of, plan)
    t_b, x_b, q_b, m_b = _run(_reference, plan)
    assert len(t_a) > 1000 and np.ptp(x_a) > 0  # EMG was produced
    assert t_a.tobytes() == t_b.tobytes() and x_a.tobytes() == x_b.tobytes()
    assert q_a == q_b and m_a == m_b
