"""``ReachingTask.quiet_t_s``: quiet steps' clock deferred, the same task.

Reference: the same task with each quiet stretch written in at once by
``quiet_advance`` (what the trial loop did before it deferred the copy). Both must
give the same events, the same states, and refuse the same times.
"""

from __future__ import annotations

import pytest

from server.task import ReachingTask, TaskTimeError, quiet_advance

from .test_reaching import OUTSIDE, config


def _pair() -> tuple[ReachingTask, ReachingTask]:
    """(deferred, advanced at once): trial 0 started at 0, then quiet steps to 0.25 s."""
    cfg = config(rest_s=1.0)
    deferred, ref = ReachingTask(cfg), ReachingTask(cfg)
    for task in (deferred, ref):
        task.start_trial(0.0, 0, 1)
    deferred.quiet_t_s = 0.25
    ref.state = quiet_advance(ref.state, 0.25)
    assert deferred.state.t_last_s == 0.0  # the deferred clock is not yet written in
    return deferred, ref


@pytest.mark.parametrize("t_s", [0.25, 0.5, 3.0])
def test_step_after_deferred_quiet_steps(t_s: float) -> None:
    deferred, ref = _pair()
    assert deferred.step(t_s, OUTSIDE) == ref.step(t_s, OUTSIDE)
    assert deferred.state == ref.state and deferred.quiet_t_s is None


@pytest.mark.parametrize(
    "call",
    [
        lambda task: task.step(0.1, OUTSIDE),
        lambda task: task.abort(0.1, "test"),
        lambda task: task.start_trial(0.1, 1, 0),
    ],
    ids=["step", "abort", "start_trial"],
)
def test_a_time_before_the_deferred_clock_is_refused(call: object) -> None:
    # 0.1 s is after the state's own t_last_s (0.0) but before the quiet steps' 0.25 s
    deferred, ref = _pair()
    for task in (ref, deferred):
        with pytest.raises(TaskTimeError):
            call(task)  # type: ignore[operator]


def test_abort_and_settled_equal_the_advanced_task() -> None:
    deferred, ref = _pair()
    assert deferred.settled() == ref.state
    deferred, ref = _pair()
    assert deferred.abort(0.5, "test") == ref.abort(0.5, "test")
    assert deferred.state == ref.state
