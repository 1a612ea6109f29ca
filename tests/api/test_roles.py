"""Every role against every endpoint and websocket: allowed and refused (issue 7 §5).

Roles: anonymous, a clinician without the CSRF header, a clinician, a participant (its
link token), an observer (its token), and a revoked participant link. Commands are
checked against the runtime's own table (``server.runtime.is_allowed``), so the test
and the server use the same source of truth.
"""

from __future__ import annotations

from typing import Any

import pytest
from starlette.websockets import WebSocketDisconnect

from server.runtime.commands import COMMAND_TYPES, Role, is_allowed

from .conftest import ORIGIN, Env

CLINICIAN_GET = [
    "/api/state",
    "/api/stats",
    "/api/sessions",
    "/api/sessions/S1",
    "/api/sessions/S1/trials",
    "/api/participants",
    "/api/protocols",
    "/api/links",
    "/api/sessions/S1/exports",
    "/api/me",
]
CLINICIAN_POST: list[tuple[str, dict]] = [
    ("/api/commands", {"type": "pause"}),
    ("/api/participants", {"code": "P77"}),
    ("/api/links", {"role": "observer"}),
    ("/api/sessions/S1/exports", {"format": "csv"}),
]


def _role_headers(env: Env, role: str) -> dict[str, str]:
    if role in ("clinician", "clinician_no_csrf"):
        csrf = env.login()
        return {"X-CSRF-Token": csrf} if role == "clinician" else {}
    return {}


@pytest.mark.parametrize(
    "role", ["anonymous", "participant", "observer", "clinician_no_csrf", "clinician"]
)
def test_clinician_api_matrix(env: Env, role: str) -> None:
    headers = _role_headers(env, role)
    if role in ("participant", "observer"):
        # A link token is no credential for the clinician API, wherever it is put.
        tok = (env.participant_link() if role == "participant" else env.observer_link()).token
        headers = {"Authorization": f"Bearer {tok}", "X-CSRF-Token": tok}
        env.client.cookies.set("il_session", tok)
    logged_in = role.startswith("clinician")
    for path in CLINICIAN_GET:
        code = env.client.get(path, headers=headers).status_code
        assert code == (200 if logged_in else 401), (role, path, code)
    for path, body in CLINICIAN_POST:
        code = env.client.post(path, json=body, headers=headers).status_code
        expected = {"clinician": (200, 201), "clinician_no_csrf": (403,)}.get(role, (401,))
        assert code in expected, (role, path, code)
    page = env.client.get("/dashboard", headers=headers, follow_redirects=False).status_code
    assert page == (200 if logged_in else 303)


def test_participant_link_matrix(env: Env) -> None:
    p = env.participant_link()
    o = env.observer_link()
    revoked = env.participant_link()
    env.svc.links.revoke(revoked.id)
    unknown = "A" * 43
    q = "questionnaire/paper?block_index=0"
    d = "questionnaire/paper/decline?block_index=0"
    pages = [("/p/{}", 303), ("/p/{}/task", 200), (f"/p/{{}}/{q}", 409), (f"/p/{{}}/{d}", 409)]
    for path_tpl, ok in pages:
        assert env.client.get(path_tpl.format(p.token), follow_redirects=False).status_code == ok
        # An observer token is not a participant token; revoked and unknown ones fail.
        assert env.client.get(path_tpl.format(o.token)).status_code == 404
        assert env.client.get(path_tpl.format(revoked.token)).status_code == 410
        assert env.client.get(path_tpl.format(unknown)).status_code == 404
    # The clinician's cookie does not open a participant page without its token.
    env.login()
    assert env.client.get(f"/p/{unknown}/task").status_code == 404


def test_observer_link_matrix(env: Env) -> None:
    p = env.participant_link()
    o = env.observer_link()
    assert env.client.get(f"/observe/{o.token}").status_code == 200
    assert env.client.get(f"/observe/{p.token}").status_code == 404
    assert env.client.get(f"/observe/{o.token}/3d/").status_code == 503  # allowed, viser off
    assert env.client.get(f"/observe/{p.token}/3d/").status_code == 403
    env.svc.links.revoke(o.id)
    assert env.client.get(f"/observe/{o.token}").status_code == 410
    assert env.client.get(f"/observe/{o.token}/3d/").status_code == 403


def _ws_ok(env: Env, path: str) -> bool:
    try:
        with env.client.websocket_connect(path, headers=ORIGIN) as ws:
            return ws.receive_json()["type"] == "snapshot"
    except WebSocketDisconnect:
        return False


def test_websocket_matrix(env: Env) -> None:
    p = env.participant_link()
    unconfirmed = env.participant_link(confirmed=False)
    o = env.observer_link()
    assert not _ws_ok(env, "/ws/clinician")  # no cookie
    assert _ws_ok(env, f"/ws/participant/{p.token}")
    assert not _ws_ok(env, f"/ws/participant/{unconfirmed.token}")  # must confirm first
    assert not _ws_ok(env, f"/ws/participant/{o.token}")
    assert _ws_ok(env, f"/ws/observer/{o.token}")
    assert not _ws_ok(env, f"/ws/observer/{p.token}")
    env.svc.links.revoke(p.id)
    assert not _ws_ok(env, f"/ws/participant/{p.token}")
    env.login()
    assert _ws_ok(env, "/ws/clinician")


COMMAND_BODIES: dict[str, dict[str, Any]] = {
    "create_session": {"participant_code": "P9"},
    "open_session": {"session_id": "S1"},
    "select_source": {"kind": "keyboard"},
    "train": {"method": "M"},
    "start_block": {"index": 0},
    "screen_report": {
        "width_px": 1280,
        "height_px": 800,
        "px_per_deg": 7.0,
        "scale": 0.7,
        "targets_visible": True,
    },
}


def _send_all_commands(ws: Any) -> dict[str, str]:
    """Send every command type once; returns type -> "result" | error code."""
    out = {}
    for kind in COMMAND_TYPES:
        ws.send_json(
            {
                "type": "command",
                "id": kind,
                "command": {"type": kind, **COMMAND_BODIES.get(kind, {})},
            }
        )
        while True:
            msg = ws.receive_json()
            if msg.get("id") == kind:
                out[kind] = "result" if msg["type"] == "result" else msg["code"]
                break
    return out


def test_command_matrix_follows_the_runtime_table(env: Env) -> None:
    env.engine.open("S1")
    p = env.participant_link()
    o = env.observer_link()
    with env.client.websocket_connect(f"/ws/participant/{p.token}", headers=ORIGIN) as ws:
        ws.receive_json()
        got_p = _send_all_commands(ws)
    with env.client.websocket_connect(f"/ws/observer/{o.token}", headers=ORIGIN) as ws:
        ws.receive_json()
        got_o = _send_all_commands(ws)
    env.login()
    with env.client.websocket_connect("/ws/clinician", headers=ORIGIN) as ws:
        ws.receive_json()
        got_c = _send_all_commands(ws)
    for role, got in ((Role.PARTICIPANT, got_p), (Role.CLINICIAN, got_c)):
        for kind in COMMAND_TYPES:
            assert got[kind] == ("result" if is_allowed(role, kind) else "forbidden"), (role, kind)
    assert set(got_o.values()) == {"forbidden"}  # observers send nothing
    handled = [(c.type, r) for c, r in env.engine.handled]
    by_participant = sorted(t for t, r in handled if r == "participant")
    assert by_participant == ["decline_questionnaire", "ready", "screen_report", "task_shown"]


def test_participant_commands_act_on_its_own_session_only(env: Env) -> None:
    env.engine.open("S1")
    p = env.participant_link("S1")
    with env.client.websocket_connect(f"/ws/participant/{p.token}", headers=ORIGIN) as ws:
        ws.receive_json()
        ws.send_json({"type": "command", "id": 1, "command": {"type": "ready", "session_id": "S2"}})
        while ws.receive_json().get("id") != 1:
            pass
    ((cmd, role),) = env.engine.handled
    assert cmd.session_id == "S1" and role == "participant"


def test_inbound_messages_per_role(env: Env) -> None:
    env.engine.open("S1")
    vemg = {"type": "virtual_emg", "wrist": 0.3, "cocontraction": 0.1, "seq": 1, "id": "v"}
    p, o = env.participant_link(), env.observer_link()
    with env.client.websocket_connect(f"/ws/observer/{o.token}", headers=ORIGIN) as ws:
        ws.receive_json()
        ws.send_json(vemg)
        assert ws.receive_json()["code"] == "forbidden"
    env.login()
    with env.client.websocket_connect("/ws/clinician", headers=ORIGIN) as ws:
        ws.receive_json()
        ws.send_json(vemg)
        assert ws.receive_json()["code"] == "forbidden"
    with env.client.websocket_connect(f"/ws/participant/{p.token}", headers=ORIGIN) as ws:
        ws.receive_json()
        ws.send_json({k: v for k, v in vemg.items() if k != "id"})
        ws.send_json({"type": "ping", "id": 5})
        while ws.receive_json()["type"] != "pong":
            pass
    ((sid, msg),) = env.engine.virtual
    assert sid == "S1" and msg.wrist == 0.3


def test_stale_participant_link_after_withdrawal(env: Env) -> None:
    """A link whose session was deleted (participant withdrawn) reaches nothing."""
    p = env.participant_link("S2")
    assert env.client.get(f"/p/{p.token}/task").status_code == 200
    env.svc.data_root.withdraw_participant("P02", confirm="P02")
    for path in (f"/p/{p.token}", f"/p/{p.token}/task", f"/p/{p.token}/questionnaire/paper"):
        resp = env.client.get(path)
        assert resp.status_code == 410 and "no longer exists" in resp.text, path
    assert not _ws_ok(env, f"/ws/participant/{p.token}")
