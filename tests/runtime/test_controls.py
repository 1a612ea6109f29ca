"""Pause, resume, redo and abort in acquisition, calibration and reaching blocks."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from server.runtime import Role, parse_command
from server.runtime._lifecycle import protocol_path
from server.storage import DataRoot
from tests.runtime.conftest import PROTOCOLS


def _to_acquisition(rig) -> None:
    rig.cmd(type="create_session", participant_code="P03", protocol="demo.toml")
    rig.cmd(type="select_source", kind="virtual", settings={})
    rig.cmd(type="start_calibration")
    rig.run_until(lambda: rig.phase == "ready", 10)
    rig.cmd(type="start_acquisition")


def test_acquisition_pause_resume_redo(rig) -> None:
    _to_acquisition(rig)
    rig.cmd(type="start_acquisition", ok=False)  # already running
    # demo.toml: rest 1 s, repetition 3 s + 2 x 0.5 s hold = 4 s
    rig.run(2.0)  # inside repetition 1
    rig.cmd(type="pause")
    assert rig.phase == "paused"
    rig.run(1.0)
    rig.cmd(type="resume")
    rig.run(5.5)  # rest + repetition 1 again (attempt 2), completes; in rest again
    rig.cmd(type="redo_repetition")
    rig.run_until(lambda: rig.phase == "ready", 40)
    kinds = [e["kind"] for e in rig.rec.of("events")]
    assert kinds.count("rep_aborted") == 1
    assert kinds.count("redo") == 1
    # 5 planned repetitions + 1 aborted by the pause + 1 voided by redo = 7 attempts
    assert kinds.count("rep_start") == 7
    assert kinds.count("rep_end") == 6
    progress = rig.rec.of("progress", "acquisition")
    assert progress[-1]["text"] == "repetition 5 of 5"
    texts = [p["text"] for p in progress]
    assert "repetition 1 of 5" in texts and "repetition 3 of 5" in texts
    s = rig.runner.session
    rig.engine.stop()
    store = DataRoot(rig.engine.data_root.path).open_session(s.session_id)
    t_cue, cue = store.read_stream("cue")
    # One cue row per 1 ms step, none missing, from the acquisition's start to its end.
    assert len(t_cue) == round((t_cue[-1] - t_cue[0]) / 1e-3) + 1
    assert (abs(t_cue[1:] - t_cue[:-1] - 1e-3) < 1e-9).all()
    # every running row carries its attempt; attempts 1..7 all appear
    assert sorted(set(cue["attempt"][cue["attempt"] > 0].astype(int))) == list(range(1, 8))
    # the measured angle of the sine source (60 deg * wrist) follows the cue
    running = cue["rep_index"] >= 0
    assert (abs(cue["q_meas_fe_rad"][running]) > 0).any()


def test_redo_after_acquisition_finished_reopens_it(rig) -> None:
    _to_acquisition(rig)
    rig.run_until(lambda: rig.phase == "ready", 40)
    step = rig.runner.last.step_index
    assert step in rig.runner.session.steps_done
    rig.cmd(type="redo_repetition")
    assert rig.phase == "acquisition"
    assert step not in rig.runner.session.steps_done
    rig.run_until(lambda: rig.phase == "ready", 10)
    assert step in rig.runner.session.steps_done
    assert [e["kind"] for e in rig.rec.of("events")].count("rep_end") == 6


def test_calibration_redo_and_abort(rig) -> None:
    rig.cmd(type="create_session", participant_code="P04", protocol="demo.toml")
    rig.cmd(type="select_source", kind="virtual", settings={})
    rig.cmd(type="start_calibration")
    rig.run(1.5)  # rest 1 s, then contracting
    rig.cmd(type="redo_repetition")  # the running contraction starts over
    rig.run(0.5)
    rig.cmd(type="abort")
    assert rig.phase == "ready"
    assert rig.runner.session.normalizer is None
    kinds = [e["kind"] for e in rig.rec.of("events")]
    assert "contraction_redo" in kinds
    assert "calibration_done" not in kinds


def test_block_abort_and_repeat_reruns_the_trial_and_abort_keeps_finished_trials(rig) -> None:
    rig.quick_blocks()
    rig.cmd(type="start_block", index=1)  # the first segment waits for the participant
    assert rig.phase == "instructions"
    rig.cmd(type="ready", role=Role.PARTICIPANT)
    rig.run_until(lambda: len(rig.rec.of("events", "trial_end")) == 1, 15)
    rig.run(2.0)  # inside trial 1
    rig.cmd(type="abort_and_repeat", ok=False)  # needs the clinician's confirmation
    rig.cmd(type="abort_and_repeat", confirm=True)
    rig.run_until(lambda: len(rig.rec.of("events", "trial_end")) == 2, 15)
    rig.cmd(type="abort")
    assert rig.phase == "ready"
    rig.cmd(type="start_block", index=1)  # restarts at the first unfinished trial (2)
    assert rig.phase == "block"  # a resumed block does not wait for the participant
    rig.run_until(lambda: rig.phase == "questionnaire", 30)
    s = rig.runner.session
    rig.engine.stop()
    store = DataRoot(rig.engine.data_root.path).open_session(s.session_id)
    rows = [(t.trial_index, t.outcome, t.attempt) for t in store.trials()]
    assert rows[0] == (0, "success", 0)
    assert rows[1] == (1, "aborted", 0)  # abort and repeat
    assert store.trials()[1].measures["reason"] == "abort_and_repeat"
    assert rows[2] == (1, "success", 1)  # re-run as a new attempt
    # The abort came while trial 2 was in its rest: it is closed as aborted, re-run later.
    assert rows[3:] == [(2, "aborted", 0), (2, "success", 1), (3, "success", 0)]
    assert [b.status for b in store.blocks()] == ["started", "interrupted", "resumed", "completed"]


def test_controls_refused_when_nothing_runs(rig) -> None:
    rig.cmd(type="pause", ok=False)  # no session
    rig.cmd(type="create_session", participant_code="P05", protocol="demo.toml")
    reasons = {
        "pause": "Nothing is running.",
        "resume": "Nothing is paused.",
        "abort": "Nothing is running.",
        "redo_repetition": "There is no repetition or contraction to redo.",
    }
    for kind, reason in reasons.items():
        assert rig.cmd(type=kind, ok=False).message == reason
    rig.cmd(type="start_block", index=0, ok=False)  # not calibrated / trained
    rig.cmd(type="start_block", index=99, ok=False)
    with pytest.raises(ValidationError, match="protocol"):
        parse_command({"type": "create_session", "participant_code": "P5", "protocol": "../x.toml"})
    with pytest.raises(ValueError, match="not a protocol file name"):
        protocol_path(PROTOCOLS, "../x.toml")
    res = rig.cmd(type="create_session", participant_code="P05", protocol="missing.toml", ok=False)
    assert "missing.toml" in res.message
