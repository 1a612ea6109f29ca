"""Error messages leak nothing (issue 13 item 10 and the standing suite).

A participant learnt another participant's session (and so their code) from the answer
to ``ready`` while another session was open: ``session S1 is not the open session
(S2)``. What a participant is shown names nothing outside their own session: no other
session id or participant code, no server path, no exception text or traceback; the
same holds for the server errors (500) of participant pages."""

from __future__ import annotations

import shutil
from typing import Any

from fastapi.testclient import TestClient

from server.api import create_app
from server.runtime.commands import CommandResult
from tests.api._support import PASSWORD, login, make_settings, real_engine_factory
from tests.api.conftest import ORIGIN, Env, _template_root

LEAKS = ("Traceback", "Error:", "Errno", 'File "', "/tmp", "/work", "/home", "sessions/")


def _clean(text: str, *forbidden: str) -> None:
    for word in (*LEAKS, *forbidden):
        assert word not in text, (word, text)


def test_ready_while_another_session_is_open_names_no_other_session(tmp_path) -> None:
    """The probe's case with the real engine: S2 (participant P02) is open, S1's
    participant presses "ready"."""
    shutil.copytree(_template_root(), tmp_path / "data")  # sessions S1 (P01), S2 (P02)
    app = create_app(make_settings(tmp_path), engine_factory=real_engine_factory)
    svc = app.state.services
    svc.accounts.add("admin", PASSWORD)
    with TestClient(app) as client:
        csrf = login(client)
        r = client.post(
            "/api/commands",
            json={"type": "open_session", "session_id": "S2"},
            headers={"X-CSRF-Token": csrf},
        )
        assert r.status_code == 200, r.text
        link = svc.links.create("participant", "S1")
        svc.links.confirm(link.token)
        with client.websocket_connect(f"/ws/participant/{link.token}", headers=ORIGIN) as ws:
            assert ws.receive_json()["type"] == "snapshot"
            ws.send_json({"type": "command", "id": "r1", "command": {"type": "ready"}})
            msg = _until(ws, "result")
    assert msg["ok"] is False and msg["id"] == "r1"
    _clean(str(msg), "S2", "P02", str(tmp_path))
    assert msg["message"]  # still says something useful


def _until(ws: Any, kind: str) -> dict[str, Any]:
    for _ in range(50):  # bounded: a broken server fails the test instead of hanging it
        msg = ws.receive_json()
        if msg.get("type") == kind:
            return msg
    raise AssertionError(f"no {kind} message")


def test_engine_error_text_never_reaches_the_participant(make_env: Any, tmp_path) -> None:
    env: Env = make_env()
    env.engine.open("S1")
    leaky = f"internal error: OSError: [Errno 28] {tmp_path}/data/S2/session.sqlite (S2, P02)"

    def handle(command: Any, role: Any) -> CommandResult:
        return CommandResult(ok=False, message=leaky, data={"session_id": "S2"})

    env.engine.handle = handle  # type: ignore[method-assign]
    link = env.participant_link()
    with env.client.websocket_connect(f"/ws/participant/{link.token}", headers=ORIGIN) as ws:
        assert ws.receive_json()["type"] == "snapshot"
        ws.send_json({"type": "command", "id": "c1", "command": {"type": "ready"}})
        msg = _until(ws, "result")
    assert msg["ok"] is False
    _clean(str(msg), "S2", "P02", str(tmp_path), "Errno")


def test_questionnaire_errors_carry_no_server_path(make_env: Any) -> None:
    env: Env = make_env()
    env.engine.open("S1")
    link = env.participant_link()
    root = str(env.svc.data_root.path)
    with env.client.websocket_connect(f"/ws/participant/{link.token}", headers=ORIGIN) as ws:
        assert ws.receive_json()["type"] == "snapshot"
        # The session's folder disappears under the open connection (a withdrawal).
        shutil.rmtree(env.svc.data_root.path / "S1")
        ws.send_json(
            {"type": "questionnaire", "id": "q1", "questionnaire_id": "paper", "block_index": 0,
             "answers": {"Q1": "x"}}
        )  # fmt: skip
        msg = _until(ws, "error")
    assert msg["id"] == "q1" and msg["code"] == "not_found"
    _clean(msg["message"], root, "S2", "P02")


def test_a_server_error_on_a_participant_page_shows_no_traceback(make_env: Any) -> None:
    env: Env = make_env()
    link = env.participant_link()
    root = str(env.svc.data_root.path)

    def snapshot(session_id: str | None = None) -> dict:
        raise RuntimeError(f"boom in {root}/S2 for P02")

    env.engine.snapshot = snapshot  # type: ignore[method-assign]
    client = TestClient(env.app, raise_server_exceptions=False)
    r = client.get(f"/p/{link.token}/questionnaire/paper?block_index=0&occasion=0")
    assert r.status_code == 500
    _clean(r.text, root, "S2", "P02", "boom")
