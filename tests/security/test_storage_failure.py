"""A storage failure during a questionnaire submission (issue 13, found by reading).

It used to answer 500 (the form) or end the websocket silently, and ``store_answers``
waited for the writer while holding the command lock. Now: the wait is bounded, the
answers are kept in memory, the clinician gets a ``storage`` fault naming the form,
the questionnaire stays open (the block does not go on), and the participant gets a
clear message with the answers kept. The write error is injected into a real store
(its answers' SQL raises "database or disk is full"); no sleeps."""

from __future__ import annotations

import sqlite3
from concurrent.futures import Future
from pathlib import Path
from typing import Any

import pytest

from server.runtime._act_questionnaire import Questionnaire
from server.runtime._answers import AnswersNotStoredError, tell_and_hold
from server.storage import Answer, _sql_write
from server.task import QuestionnaireStep
from tests.api.conftest import ORIGIN, Env, form_csrf
from tests.runtime.conftest import Rig


def _answers(occasion: int = 0) -> list[Answer]:
    return [
        Answer(
            "paper", 2, f"Q{i + 1}", f"v{i}", i, "2026-01-01T10:00Z", "2026-01-01T10:01Z", occasion
        )
        for i in range(3)
    ]


def _waiting_rig(tmp_path: Path, **config: Any) -> Rig:
    """A real engine with a session whose questionnaire ("paper", block 2) waits."""
    rig = Rig(tmp_path, **config)
    rig.cmd(type="create_session", participant_code="P21", protocol="demo.toml")
    runner = rig.runner
    step = next(
        p for p in runner.session.plan if isinstance(p, QuestionnaireStep) and p.block_index == 2
    )
    with rig.engine.exclusive():
        runner.begin(Questionnaire(step, 0), runner.session.t_sim_s)
    return rig


def _faults(rig: Rig) -> list[dict]:
    out = []
    for topic, payload in rig.rec.items:
        body = payload.to_wire() if hasattr(payload, "to_wire") else payload
        if topic == "events" and body.get("kind") == "fault" and body.get("fault") == "storage":
            out.append(body)
    return out


def test_disk_full_keeps_the_answers_tells_the_clinician_and_holds_the_block(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    rig = _waiting_rig(tmp_path)
    real = _sql_write.prepare_answers

    def disk_full(answers: Any) -> Any:
        real(answers)  # validated as usual; the write itself fails

        def op(conn: sqlite3.Connection) -> int:
            raise sqlite3.OperationalError("database or disk is full")

        return op

    monkeypatch.setattr(_sql_write, "prepare_answers", disk_full)
    sid = rig.runner.session.session_id
    with pytest.raises(AnswersNotStoredError, match="paper"):
        rig.engine.store_answers(sid, _answers())
    # Kept in memory, by form, until stored or refused.
    assert rig.engine.unstored.get(sid, "paper", 2, 0) == _answers()
    # The clinician is told, plainly, naming the form and what to do.
    (fault,) = _faults(rig)[:1]
    assert "questionnaire 'paper'" in fault["message"] and "kept in memory" in fault["message"]
    # The questionnaire stays open: the block does not go on without the record.
    assert isinstance(rig.runner.activity, Questionnaire) and not rig.runner.activity.done
    # Nothing hangs: the command lock is free, and a second try fails at once.
    assert rig.engine._command_lock.acquire(blocking=False)
    rig.engine._command_lock.release()
    with pytest.raises(AnswersNotStoredError):
        rig.engine.store_answers(sid, _answers())
    assert rig.engine.unstored.forms() == [(sid, "paper", 2, 0)]


def test_a_write_that_never_confirms_is_bounded(tmp_path: Path) -> None:
    rig = _waiting_rig(tmp_path, answers_timeout_s=0.05)
    writer = rig.runner.session.writer
    pending: Future[int] = Future()  # never resolved: a wedged disk
    writer.append_answers = lambda answers, **kw: pending  # type: ignore[method-assign]
    sid = rig.runner.session.session_id
    with pytest.raises(AnswersNotStoredError, match=r"did not confirm within 0\.05 s"):
        rig.engine.store_answers(sid, _answers())
    assert rig.engine.unstored.get(sid, "paper", 2, 0) == _answers()
    assert isinstance(rig.runner.activity, Questionnaire)


def test_a_running_block_is_paused() -> None:
    class Act:
        paused = False
        reason = ""

        def pause(self, t_s: float, session: Any, reason: str = "clinician") -> None:
            self.paused, self.reason = True, reason

    class Runner:
        activity = Act()
        session = None

    told: list[tuple] = []

    class Faults:
        def record(self, *args: Any) -> None:
            told.append(args)

    runner = Runner()
    tell_and_hold(runner, Faults(), 1.5, AnswersNotStoredError("answers: storage failed"))
    assert runner.activity.paused and told[0][0] == "storage" and told[0][1] == 1.5
    assert runner.activity.reason == "answers_not_stored"


def test_a_running_calibration_is_paused_with_the_reason() -> None:
    """The real calibration activity, not a double: every pausable activity takes the
    engine's reason (a signature without it made the pause fail silently)."""
    from server.runtime._act_setup import Calibration

    emitted: list[tuple] = []

    class Session:
        def emit(self, kind: str, t_s: float, payload: Any = None, **kw: Any) -> None:
            emitted.append((kind, t_s, payload))

    class Runner:
        activity = Calibration(0, ("co_contraction",), 1.0, 0.5)
        session = Session()

    class Faults:
        def record(self, *args: Any) -> None:
            pass

    runner = Runner()
    tell_and_hold(runner, Faults(), 2.0, AnswersNotStoredError("answers: storage failed"))
    assert runner.activity.paused
    assert ("paused", 2.0, {"phase": "calibration", "reason": "answers_not_stored"}) in emitted


def _failing_store(env: Env) -> None:
    def store_answers(session_id: str, answers: Any) -> int:
        raise AnswersNotStoredError("answers to questionnaire 'paper': storage failed (disk full)")

    env.engine.store_answers = store_answers  # type: ignore[method-assign]


def test_the_participant_gets_a_clear_message_and_keeps_the_answers(make_env: Any) -> None:
    env: Env = make_env()
    env.engine.open("S1", questionnaire={"id": "paper", "block_index": 0, "occasion": 0})
    _failing_store(env)
    link = env.participant_link()
    url = f"/p/{link.token}/questionnaire/paper?block_index=0&occasion=0"
    page = env.client.get(url)
    assert page.status_code == 200, page.text
    data = {"csrf_token": form_csrf(page.text), "item_Q4": "my own words"}
    data |= {f"item_Q{i}": "poor" for i in (1, 2, 3)} | {"item_Q5": "a", "item_Q6": "b"}
    r = env.client.post(url, data=data)
    assert r.status_code == 503
    assert "could not be saved" in r.text and "my own words" in r.text  # the form, kept
    with env.client.websocket_connect(f"/ws/participant/{link.token}", headers=ORIGIN) as ws:
        assert ws.receive_json()["type"] == "snapshot"
        ws.send_json(
            {"type": "questionnaire", "id": "q1", "questionnaire_id": "paper", "block_index": 0,
             "answers": {"Q1": "poor", "Q2": "poor", "Q3": "poor", "Q4": "a", "Q5": "b",
                         "Q6": "c"}}
        )  # fmt: skip
        msg = ws.receive_json()
        while msg.get("type") != "result":
            msg = ws.receive_json()
        assert msg["ok"] is False and msg["data"]["status"] == "storage_failed"
        assert "could not be saved" in msg["message"]
        ws.send_json({"type": "ping", "id": 7})  # the connection goes on
        while msg.get("type") != "pong":
            msg = ws.receive_json()
        assert msg["id"] == 7
