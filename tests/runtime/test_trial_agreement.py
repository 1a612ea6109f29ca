"""The participant's screen and the engine agree; pause means pause (issue 14,
defects 1, 7 and 8). Fake clock; the trials already done are marked so a test starts
where it needs to be (at a mid-block questionnaire) without running them."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from server.runtime import Role
from server.storage import DataRoot
from tests.runtime._doubles import SineSource
from tests.runtime.conftest import Rig

FF_BLOCK = 2  # demo.toml "M force field": 4 trials, a questionnaire every 2


def _ticks(rig: Rig, seconds: float) -> None:
    """Run the loop without the scripted participant (nobody acknowledges anything)."""
    rig.engine.run_ticks(round(seconds * rig.engine.config.tick_hz))


def _at_mid_block_questionnaire(rig: Rig) -> None:
    rig.quick_blocks()
    rig.runner.trials_done.update({(FF_BLOCK, 0), (FF_BLOCK, 1)})
    rig.runner.blocks_started.add(FF_BLOCK)
    rig.cmd(type="start_block", index=FF_BLOCK)
    _ticks(rig, 0.1)
    assert rig.phase == "questionnaire"


def test_no_trial_starts_before_the_page_shows_the_task(rig) -> None:
    _at_mid_block_questionnaire(rig)
    sid = rig.runner.session.session_id
    rig.cmd(type="task_shown", trial=2, role=Role.PARTICIPANT, ok=False)  # a form is shown
    assert rig.engine.questionnaire_answered(sid, "paper", 0).ok
    assert rig.phase == "block"
    _ticks(rig, 3.0)  # the page still shows "Thank you / Continue"
    assert rig.rec.of("events", "trial_start") == []
    snap = rig.engine.snapshot()
    assert snap["awaiting_task_shown"] is True and snap["trial_index"] == 2
    res = rig.cmd(type="task_shown", trial=1, role=Role.PARTICIPANT, ok=False)  # stale page
    assert "trial 2" in res.message and "next is trial 3" in res.message
    rig.cmd(type="task_shown", trial=2, role=Role.PARTICIPANT)
    _ticks(rig, 0.1)
    (start,) = rig.rec.of("events", "trial_start")
    assert start["trial_index"] == 2
    assert rig.engine.snapshot()["awaiting_task_shown"] is False


class _VirtualRig(Rig):
    """The "virtual" source looks at the screen, like the virtual participant."""

    def _source(self, kind: str, settings: dict, clock_fn: Any, data_dir: Path) -> Any:
        src = _LookingSource(clock_fn)
        self.sources.append(src)
        return src


class _LookingSource(SineSource):
    def attach_screen(self, fn: Any) -> None:
        self.screen = fn


def test_the_virtual_participant_presses_ready_and_shows_the_task(tmp_path: Path) -> None:
    rig = _VirtualRig(tmp_path)
    try:
        rig.quick_blocks()
        rig.cmd(type="start_block", index=1)
        assert rig.phase == "instructions"
        _ticks(rig, 2.0)  # nobody presses anything on a page
        assert rig.phase == "block"
        (ready,) = rig.rec.of("events", "participant_ready")
        assert ready["by"] == "virtual_participant"
        (shown,) = rig.rec.of("events", "task_shown")
        assert shown["by"] == "virtual_participant"
        _ticks(rig, 2.0)
        assert rig.rec.of("events", "trial_start")
    finally:
        rig.engine.stop()


def test_pause_freezes_the_trial_and_resume_continues_it(rig) -> None:
    rig.quick_blocks()
    rig.cmd(type="start_block", index=1)
    rig.cmd(type="ready", role=Role.PARTICIPANT)
    rig.run_until(lambda: rig.engine.snapshot()["state"]["dwell_progress"] > 0.2, 15)
    assert not rig.rec.of("events", "trial_end")
    rig.cmd(type="pause")
    rig.run(0.1)  # a frame from inside the pause
    before = rig.engine.snapshot()["state"]
    rig.run(5.0)  # longer than the dwell: a running clock would have ended the trial
    during = rig.engine.snapshot()["state"]
    assert during["paused"] is True and during["target_deg"] == before["target_deg"]
    assert during["dwell_progress"] == pytest.approx(before["dwell_progress"])
    assert during["q_f_deg"] == before["q_f_deg"]  # the plant is held
    assert rig.rec.of("events", "trial_end") == [] and rig.rec.of("events", "trial_aborted") == []
    rig.cmd(type="resume")
    rig.run_until(lambda: len(rig.rec.of("events", "trial_end")) == 1, 15)
    sid = rig.runner.session.session_id
    rig.engine.stop()
    (first, *_) = DataRoot(rig.engine.data_root.path).open_session(sid).trials()
    assert (first.trial_index, first.outcome, first.attempt) == (0, "success", 0)
    assert first.measures["pauses"] == 1
    assert first.measures["paused_s"] == pytest.approx(5.1, abs=0.01)
    # the task's clock excludes the pause
    assert first.measures["elapsed_s"] < first.end_t_s - first.start_t_s - 5.0
    assert math.isfinite(first.measures["elapsed_s"])


def test_the_screen_the_page_reports_is_checked_and_stored(rig) -> None:
    rig.quick_blocks()
    screen = {"width_px": 640, "height_px": 480, "px_per_deg": 3.0, "scale": 0.3}
    rig.cmd(type="screen_report", role=Role.PARTICIPANT, targets_visible=False, **screen)
    res = rig.cmd(type="start_block", index=1, ok=False)
    assert "does not show every target" in res.message
    rig.cmd(type="screen_report", role=Role.PARTICIPANT, targets_visible=True, **screen)
    rig.cmd(type="start_block", index=1)
    rig.cmd(type="ready", role=Role.PARTICIPANT)
    rig.run_until(lambda: len(rig.rec.of("events", "trial_end")) == 1, 15)
    sid = rig.runner.session.session_id
    rig.engine.stop()
    (first, *_) = DataRoot(rig.engine.data_root.path).open_session(sid).trials()
    assert first.measures["screen"] == {**screen, "targets_visible": True}
