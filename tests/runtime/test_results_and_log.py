"""Results after every step, a readable event log and questionnaires both sides agree on
(issue 14, defects 2, 7, 8 and 9). Fake clock; steps already done are marked where a
test only needs the state after them."""

from __future__ import annotations

from typing import Any

import pytest

from server.runtime import QuestionnaireClosedError, Role
from server.storage import Answer
from server.task import AcquisitionStep
from tests.runtime.conftest import Rig
from tests.runtime.test_trial_agreement import _at_mid_block_questionnaire, _ticks


def _answers(block_index: int, occasion: int) -> list[Answer]:
    return [
        Answer(
            questionnaire_id="paper",
            block_index=block_index,
            item_id=f"Q{i}",
            value="mostly_good" if i <= 3 else "none",
            shown_order=i - 1,
            shown_at_utc="2026-12-18T10:00:00+00:00",
            answered_at_utc="2026-12-18T10:01:00+00:00",
            occasion=occasion,
        )
        for i in range(1, 7)
    ]


def test_a_skip_closes_the_form_and_a_racing_submission_is_refused(rig) -> None:
    _at_mid_block_questionnaire(rig)
    sid = rig.runner.session.session_id
    q = rig.engine.snapshot()["questionnaire"]
    assert q["mid_block"] is True  # after 2 of 4 trials: "the trials you have just done"
    rig.cmd(type="skip_questionnaire")
    (closed,) = rig.rec.of("events", "questionnaire_closed")
    assert (closed["outcome"], closed["by"]) == ("skipped", "clinician")
    with pytest.raises(QuestionnaireClosedError, match="clinician skipped it"):
        rig.engine.store_answers(sid, _answers(2, 0))
    rig.runner.session.writer.flush()
    assert rig.runner.session.store.answers() == []  # refused, so nothing stored


def test_answers_stored_first_close_the_form_and_a_late_skip_is_refused(rig) -> None:
    _at_mid_block_questionnaire(rig)
    sid = rig.runner.session.session_id
    assert rig.engine.store_answers(sid, _answers(2, 0)) == 6
    assert rig.phase == "block"  # closed when stored: the block goes on
    (closed,) = rig.rec.of("events", "questionnaire_closed")
    assert (closed["outcome"], closed["by"]) == ("answered", "participant")
    res = rig.cmd(type="skip_questionnaire", ok=False)
    assert res.message == "No questionnaire is waiting."
    assert rig.engine.questionnaire_answered(sid, "paper", 0).ok  # the API's confirmation
    assert rig.rec.of("events", "questionnaire_skipped") == []


def test_the_event_log_is_in_time_order_and_faults_collapse_by_kind(rig) -> None:
    rig.cmd(type="create_session", participant_code="P01", protocol="demo.toml")
    rig.cmd(type="select_source", kind="virtual", settings={})
    s = rig.runner.session
    for i in range(600):
        rig.engine.faults.record("catchup_limited", 10.0 + i, "3 periods late")
    s.emit("late_source_event", 1.0)  # a thread's event with an older time
    s.emit("no_time_event", None)
    rig.run(0.5)
    times = [e["t_s"] for e in rig.rec.of("events")]
    assert times == sorted(times)
    snap = rig.engine.snapshot()
    (row,) = [r for r in snap["fault_summary"] if r["fault"] == "catchup_limited"]
    assert row["count"] == 600 and (row["first_t_s"], row["last_t_s"]) == (10.0, 609.0)
    assert "fell more than 100 ms behind" in row["explanation"]
    assert not any(e["kind"] == "fault" for e in snap["recent_events"])


def test_signal_check_and_calibration_show_their_results(rig) -> None:
    rig.cmd(type="create_session", participant_code="P01", protocol="demo.toml")
    rig.cmd(type="select_source", kind="virtual", settings={})
    rig.cmd(type="signal_check")
    rig.run(1.0)
    rig.cmd(type="abort")  # the remaining time is cleared
    assert rig.engine.snapshot()["progress_by_kind"]["signal_check"]["remaining_s"] is None
    rig.cmd(type="signal_check")
    rig.run_until(lambda: rig.phase == "ready", 5)
    rig.cmd(type="start_calibration")
    rig.run_until(lambda: rig.phase == "ready", 10)
    results = rig.engine.snapshot()["results"]
    sc = results["signal_check"]
    assert len(sc["rms_per_channel"]) == 8 and sc["flat_below_rms"] == 0.5
    assert sc["no_signal_after_s"] == rig.engine.config.stall_timeout_s
    cal = results["calibration"]
    assert len(cal["max_rms_per_channel"]) == 8 and min(cal["max_rms_per_channel"]) > 0


def _with_training_data(rig: Rig) -> None:
    rig.cmd(type="create_session", participant_code="P01", protocol="demo.toml")
    rig.cmd(type="select_source", kind="virtual", settings={})
    s = rig.runner.session
    s.steps_done.update(st.index for st in s.plan if isinstance(st, AcquisitionStep))


def test_training_shows_rmse_against_the_trivial_predictor(rig) -> None:
    _with_training_data(rig)

    def train(method: str, dataset: Any, progress_cb: Any) -> dict:
        progress_cb({"evaluations": 0, "max_evaluations": 1})  # a B-like fit in one go
        ev = {"validation": {"rmse_q_f_rad": 0.10}, "trivial": {"validation": {"rmse_rad": 0.40}}}
        return {"method": method, "evaluation": ev}

    rig.trainer.train = train  # type: ignore[method-assign]
    rig.cmd(type="train", method="B")
    rig.run(0.3)
    (done,) = rig.rec.of("events", "training_done")
    res = done["result"]
    assert res["validation_rmse_q_f_rad"] == 0.10 and res["trivial_validation_rmse_rad"] == 0.40
    assert res["better_than_trivial"] is True
    assert rig.engine.snapshot()["results"]["training-B"]["rmse_ratio_to_trivial"] == 0.25
    running = [p for p in rig.rec.of("progress", "training") if p.get("state") == "running"]
    assert all(p.get("max_evaluations") is None for p in running)  # never "0 / 1 evaluations"


def test_a_training_failure_names_no_server_path(rig) -> None:
    _with_training_data(rig)

    def train(method: str, dataset: Any, progress_cb: Any) -> dict:
        raise ValueError("/srv/data/sessions/P01-x: the angle stream holds 0 samples")

    rig.trainer.train = train  # type: ignore[method-assign]
    rig.cmd(type="train", method="M")
    rig.run(0.3)
    (failed,) = rig.rec.of("events", "training_failed")
    assert failed["error"] == "the session data: the angle stream holds 0 samples"
    assert "/" not in failed["error"] and "ValueError" not in failed["error"]


def test_a_form_waits_for_a_person_and_a_decline_closes_it(rig) -> None:
    """A questionnaire waits for a person even with a virtual source: only answers, a
    decline or the clinician's skip end it (the form is not the virtual participant's)."""
    _at_mid_block_questionnaire(rig)
    _ticks(rig, 3.0)
    assert rig.phase == "questionnaire"
    rig.cmd(type="decline_questionnaire", role=Role.PARTICIPANT, questionnaire_id="paper")
    assert rig.rec.of("events", "questionnaire_closed")[-1]["outcome"] == "declined"


def test_the_report_is_built_on_the_server_with_progress(tmp_path) -> None:
    built: list[str] = []

    def reporter(folder: Any, say: Any) -> Any:
        say("measures of 4 trials")
        built.append(folder.name)
        (folder / "report.html").write_text("<html>report</html>")
        return folder / "report.html"

    # the seam Engine(..., reporter=); the analysis itself is tested elsewhere
    rig = Rig(tmp_path, reporter=reporter)
    try:
        rig.cmd(type="create_session", participant_code="P01", protocol="demo.toml")
        sid = rig.runner.session.session_id
        snap = rig.engine.snapshot()
        (e,) = [e for e in snap["allowed_commands"] if e["command"] == "report"]
        assert e["allowed"] is False and "No trial is finished" in e["reason"]
        rig.runner.trials_done.add((0, 0))
        rig.cmd(type="report")
        rig.run(0.1)
        assert built == [sid]
        (done,) = rig.rec.of("events", "report_done")
        assert done["result"]["report_url"] == f"/sessions/{sid}/report"
        assert rig.engine.snapshot()["results"]["report"]["report_url"].endswith("/report")
        states = [p["state"] for p in rig.rec.of("progress", "report")]
        assert states[0] == "running" and states[-1] == "done"
    finally:
        rig.engine.stop()
