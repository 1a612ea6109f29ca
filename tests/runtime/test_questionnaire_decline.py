"""Declining (participant) and skipping (clinician) a questionnaire, on the fake clock.

protocols/demo.toml, block 2 ("M force field", 4 trials): a questionnaire every 2
trials, so trials -> questionnaire (occasion 0) -> trials -> questionnaire (occasion 1).
"""

from __future__ import annotations

from datetime import datetime
from pathlib import Path

from server.runtime import Role
from server.storage import DataRoot
from server.task import QuestionnaireStep
from tests.runtime.conftest import Rig

BLOCK = 2


def _to_questionnaire(rig: Rig) -> dict:
    rig.run_until(lambda: rig.phase == "questionnaire", 40)
    return rig.engine.snapshot()["session"]["questionnaire"]


def _steps(rig: Rig) -> list[QuestionnaireStep]:
    plan = rig.runner.session.plan
    return [p for p in plan if isinstance(p, QuestionnaireStep) and p.block_index == BLOCK]


def _block_left(rig: Rig) -> list[int]:
    """Plan steps of the block not done yet."""
    s = rig.runner.session
    return [
        p.index
        for p in s.plan
        if getattr(p, "block_index", None) == BLOCK and p.index not in s.steps_done
    ]


def test_decline_and_skip_record_an_event_and_the_block_goes_on(tmp_path: Path) -> None:
    rig = Rig(tmp_path)
    rig.quick_blocks()
    s = rig.runner.session
    q_steps = _steps(rig)
    assert len(q_steps) == 2
    rig.cmd(type="decline_questionnaire", role=Role.PARTICIPANT, ok=False)  # none waits
    rig.cmd(type="start_block", index=BLOCK)
    rig.cmd(type="ready", role=Role.PARTICIPANT)
    q = _to_questionnaire(rig)
    assert (q["id"], q["block_index"], q["occasion"]) == ("paper", BLOCK, 0)

    # A decline naming another form (a stale page) is refused; the clinician cannot
    # decline in the participant's name (it skips, with its own command).
    res = rig.cmd(type="decline_questionnaire", role=Role.PARTICIPANT, occasion=1, ok=False)
    assert "questionnaire 'paper' of block 3" in res.message and "is waiting" in res.message
    rig.cmd(type="decline_questionnaire", ok=False)
    assert rig.phase == "questionnaire"

    t_decline = s.t_sim_s
    res = rig.cmd(
        type="decline_questionnaire",
        role=Role.PARTICIPANT,
        questionnaire_id="paper",
        block_index=BLOCK,
        occasion=0,
    )
    assert res.message == "questionnaire declined"
    # The block's next segment starts at once (no instructions wait mid-block).
    assert rig.phase == "block"
    assert q_steps[0].index in s.steps_done
    (ev,) = rig.rec.of("events", "questionnaire_declined")
    assert ev["t_s"] == t_decline
    assert (ev["questionnaire"], ev["block_index"], ev["occasion"], ev["by"]) == (
        "paper",
        BLOCK,
        0,
        "participant",
    )
    assert datetime.fromisoformat(ev["at_utc"]).utcoffset() is not None  # a UTC time

    q = _to_questionnaire(rig)
    assert q["occasion"] == 1
    rig.cmd(type="skip_questionnaire", role=Role.PARTICIPANT, ok=False)  # clinician only
    t_skip = s.t_sim_s
    rig.cmd(type="skip_questionnaire", reason="  participant tired  ", occasion=1)
    # The last questionnaire of the block: the runner waits for the next plan step.
    assert rig.phase == "ready"
    assert q_steps[1].index in s.steps_done
    assert rig.runner.activity is None and _block_left(rig) == []
    (ev,) = rig.rec.of("events", "questionnaire_skipped")
    assert (ev["t_s"], ev["by"], ev["reason"], ev["occasion"]) == (
        t_skip,
        "clinician",
        "participant tired",
        1,
    )
    assert rig.rec.of("events", "questionnaire_answered") == []
    sid = s.session_id
    rig.engine.stop()

    store = DataRoot(tmp_path / "data").open_session(sid)
    assert store.answers() == []
    declined = store.events("questionnaire_declined")
    skipped = store.events("questionnaire_skipped")
    assert [(e.t_s, e.payload["by"]) for e in declined] == [(t_decline, "participant")]
    assert [(e.t_s, e.payload["reason"]) for e in skipped] == [(t_skip, "participant tired")]
    done = {e.payload["step_index"]: e.payload["outcome"] for e in store.events("step_done")}
    assert done[q_steps[0].index] == "declined" and done[q_steps[1].index] == "skipped"

    # Reopened, the session does not ask these questionnaires again.
    rig2 = Rig(tmp_path)
    rig2.cmd(type="open_session", session_id=sid)
    assert {q_steps[0].index, q_steps[1].index} <= rig2.runner.session.steps_done
    assert _block_left(rig2) == []
    rig2.engine.stop()


def test_a_decline_for_the_wrong_block_or_questionnaire_is_refused(rig) -> None:
    rig.quick_blocks()
    rig.cmd(type="start_block", index=BLOCK)
    rig.cmd(type="ready", role=Role.PARTICIPANT)
    _to_questionnaire(rig)
    for wrong in ({"block_index": BLOCK + 1}, {"questionnaire_id": "other"}):
        rig.cmd(type="skip_questionnaire", ok=False, **wrong)
    assert rig.phase == "questionnaire"
    assert rig.rec.of("events", "questionnaire_skipped") == []
    assert _steps(rig)[0].index not in rig.runner.session.steps_done
