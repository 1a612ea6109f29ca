"""Questionnaire forms against the real Engine: answers stored through
``Engine.store_answers``, a participant's decline and a clinician's skip move the
protocol on. The engine is put at the questionnaire step of tests/data/api/protocols/
e2e.toml directly (the trials before it are what test_e2e_engine covers)."""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient

from server.api import create_app
from server.runtime import Role, parse_command
from server.storage import DataRoot
from server.task import QuestionnaireStep

from ._support import PASSWORD, login, make_settings, real_engine_factory
from .conftest import form_csrf

ANSWERS = {"Q1": "poor", "Q2": "poor", "Q3": "mostly_good", "Q4": "no", "Q5": "x", "Q6": "y"}
FORM = "/p/{}/questionnaire/paper?block_index=0&occasion=0"
DECLINE = "/p/{}/questionnaire/paper/decline?block_index=0&occasion=0"


class Live:
    """The app with the real engine, a session waiting at its questionnaire and a
    confirmed participant link."""

    def __init__(self, client: TestClient, app: Any) -> None:
        self.client = client
        self.svc = app.state.services
        self.engine = self.svc.engine
        create = {"type": "create_session", "participant_code": "P01", "protocol": "e2e.toml"}
        res = self.engine.handle(parse_command(create), Role.CLINICIAN)
        assert res.ok, res.message
        self.sid = res.data["session_id"]
        runner = self.engine.runner
        plan = runner.session.plan
        self.step = next(p for p in plan if isinstance(p, QuestionnaireStep))
        with self.engine.exclusive():  # as if the steps before it had run
            runner.session.steps_done.update(p.index for p in plan if p.index < self.step.index)
        res = self.engine.handle(parse_command({"type": "next_step"}), Role.CLINICIAN)
        assert res.ok and self.engine.runner.phase == "questionnaire", res.message
        link = self.svc.links.create("participant", self.sid)
        self.svc.links.confirm(link.token)
        self.token = link.token

    def kinds(self) -> list[str]:
        return [e["kind"] for e in self.engine.runner.session.recent_events]

    def stored(self) -> DataRoot:
        self.engine.runner.session.writer.flush()
        return DataRoot(self.svc.data_root.path).open_session(self.sid)


@pytest.fixture
def live(tmp_path) -> Iterator[Live]:
    app = create_app(make_settings(tmp_path), engine_factory=real_engine_factory)
    app.state.services.accounts.add("admin", PASSWORD)
    with TestClient(app) as client:
        yield Live(client, app)


def test_answers_are_stored_through_the_engines_public_method(live: Live, monkeypatch) -> None:
    calls: list[tuple[str, int]] = []
    store_answers = live.engine.store_answers

    def spy(session_id: str, answers: Any) -> int:
        calls.append((session_id, len(answers)))
        return store_answers(session_id, answers)

    monkeypatch.setattr(live.engine, "store_answers", spy)
    html = live.client.get(FORM.format(live.token)).text
    hidden = dict(re.findall(r'<input type="hidden" name="([a-z_]+)" value="([^"]*)"', html))
    data = {**hidden, **{f"item_{k}": v for k, v in ANSWERS.items()}}
    resp = live.client.post(FORM.format(live.token), data=data)
    assert resp.status_code == 200, resp.text
    assert calls == [(live.sid, len(ANSWERS))]
    assert live.step.index in live.engine.runner.session.steps_done
    assert "questionnaire_answered" in live.kinds()
    store = live.stored()
    assert [(a.item_id, a.value) for a in store.answers()] == list(ANSWERS.items())


def test_a_participants_decline_moves_the_real_engine_on(live: Live) -> None:
    page = live.client.get(DECLINE.format(live.token))
    assert page.status_code == 200
    resp = live.client.post(DECLINE.format(live.token), data={"csrf_token": form_csrf(page.text)})
    assert resp.status_code == 200, resp.text
    runner = live.engine.runner
    assert runner.activity is None and live.step.index in runner.session.steps_done
    assert "questionnaire_declined" in live.kinds()
    store = live.stored()
    assert store.answers() == []
    (ev,) = store.events("questionnaire_declined")
    assert ev.payload["by"] == "participant" and ev.payload["at_utc"]
    assert ev.t_s is not None
    # The form is closed now.
    assert live.client.get(FORM.format(live.token)).status_code == 409


def test_the_clinician_skips_through_the_commands_route(live: Live) -> None:
    csrf = login(live.client)
    cmd = {"type": "skip_questionnaire", "session_id": live.sid, "reason": "no time left"}
    resp = live.client.post("/api/commands", json=cmd, headers={"X-CSRF-Token": csrf})
    assert resp.status_code == 200, resp.text
    assert resp.json()["message"] == "questionnaire skipped"
    assert live.step.index in live.engine.runner.session.steps_done
    (ev,) = live.stored().events("questionnaire_skipped")
    assert (ev.payload["by"], ev.payload["reason"]) == ("clinician", "no time left")
    again = live.client.post("/api/commands", json=cmd, headers={"X-CSRF-Token": csrf})
    assert (
        again.status_code == 409
        and "no questionnaire is waiting" in again.json()["message"].lower()
    )


def test_answers_sent_after_a_skip_are_refused_in_words_and_not_stored(live: Live) -> None:
    """The form was open on the participant's screen when the clinician skipped it: the
    submission is refused with a message saying so, never stored as well as skipped."""
    html = live.client.get(FORM.format(live.token)).text  # the form is on the screen
    csrf = login(live.client)
    cmd = {"type": "skip_questionnaire", "session_id": live.sid}
    assert live.client.post("/api/commands", json=cmd, headers={"X-CSRF-Token": csrf}).is_success
    hidden = dict(re.findall(r'<input type="hidden" name="([a-z_]+)" value="([^"]*)"', html))
    data = {**hidden, **{f"item_{k}": v for k, v in ANSWERS.items()}}
    resp = live.client.post(FORM.format(live.token), data=data)
    assert resp.status_code == 409
    # the participant reads what happened to the answers and what to do next
    assert "closed by the study team before your answers arrived" in resp.text
    assert "they were not recorded. Please continue with the task." in resp.text
    store = live.stored()
    assert store.answers() == []
    assert len(store.events("questionnaire_skipped")) == 1
