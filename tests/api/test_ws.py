"""The websocket protocol through the app (TestClient): snapshot, errors, Origin, closing."""

from __future__ import annotations

import json

import pytest
from starlette.websockets import WebSocketDisconnect

from server.runtime.payloads import StateFrame, make_event

from .conftest import ORIGIN, Env


def _until(ws, pred, limit: int = 500) -> dict:
    for _ in range(limit):
        msg = ws.receive_json()
        if pred(msg):
            return msg
    raise AssertionError("message not received")


def test_snapshot_first_and_full_state_on_reconnect(env: Env) -> None:
    env.login()
    env.engine.open("S1", phase="ready", plan=[{"kind": "signal_check"}])
    with env.client.websocket_connect("/ws/clinician", headers=ORIGIN) as ws:
        first = ws.receive_json()
    assert first["type"] == "snapshot" and first["role"] == "clinician"
    assert first["data"]["session_id"] == "S1" and first["data"]["phase"] == "ready"
    assert set(first["seq"]) == {"state", "events", "progress", "session", "health"}
    env.engine.snap["phase"] = "block"  # the state changes while the client is away
    with env.client.websocket_connect("/ws/clinician", headers=ORIGIN) as ws:
        again = ws.receive_json()
    assert again["type"] == "snapshot" and again["data"]["phase"] == "block"


def test_published_items_follow_the_snapshot_with_seq(env: Env) -> None:
    env.login()
    with env.client.websocket_connect("/ws/clinician", headers=ORIGIN) as ws:
        snap = ws.receive_json()
        env.svc.hub.publish("events", make_event("x", None, "S1", {}))
        env.svc.hub.publish("events", make_event("y", None, "S1", {}))
        a = _until(ws, lambda m: m["type"] == "events")
        b = _until(ws, lambda m: m["type"] == "events")
    assert (a["data"]["kind"], b["data"]["kind"]) == ("x", "y")
    assert b["seq"] == a["seq"] + 1 == snap["seq"]["events"] + 2


@pytest.mark.parametrize(
    "frame",
    [
        "{oops",
        '{"type":"command","command":{"type":"start_block","index":-1}}',
        '{"type":"command","command":{"type":"no_such_command"}}',
        '{"type":"teleport"}',
    ],
)
def test_malformed_messages_get_an_error_and_the_connection_stays(env: Env, frame: str) -> None:
    env.login()
    with env.client.websocket_connect("/ws/clinician", headers=ORIGIN) as ws:
        ws.receive_json()
        ws.send_text(frame)
        err = _until(ws, lambda m: m["type"] == "error")
        assert err["code"] in {"malformed", "invalid", "forbidden", "unknown_type"}
        ws.send_json({"type": "ping", "id": 7})
        assert _until(ws, lambda m: m["type"] == "pong")["id"] == 7
    assert env.engine.handled == []


def test_oversized_and_binary_messages(env: Env) -> None:
    env.login()
    limit = env.svc.settings.ws_max_message_bytes
    with env.client.websocket_connect("/ws/clinician", headers=ORIGIN) as ws:
        ws.receive_json()
        ws.send_text(json.dumps({"type": "ping", "pad": "x" * limit}))
        assert _until(ws, lambda m: m["type"] == "error")["code"] == "too_large"
        ws.send_bytes(b"\x00\x01\x02")
        assert _until(ws, lambda m: m["type"] == "error")["code"] == "malformed"
        ws.send_bytes(b'{"type":"ping","id":1}')  # JSON in a binary frame is accepted
        assert _until(ws, lambda m: m["type"] == "pong")["id"] == 1


@pytest.mark.parametrize("origin", [None, "http://evil.example", "null", "http://testserver:81"])
def test_foreign_or_missing_origin_is_refused_everywhere(env: Env, origin: str | None) -> None:
    env.login()
    p, o = env.participant_link(), env.observer_link()
    headers = {} if origin is None else {"origin": origin}
    for path in ("/ws/clinician", f"/ws/participant/{p.token}", f"/ws/observer/{o.token}"):
        with (
            pytest.raises(WebSocketDisconnect) as info,
            env.client.websocket_connect(path, headers=headers) as ws,
        ):
            ws.receive_json()
        assert info.value.code == 1008, path


def test_revoking_a_link_closes_its_websocket(env: Env) -> None:
    csrf = env.login()
    p = env.participant_link()
    with env.client.websocket_connect(f"/ws/participant/{p.token}", headers=ORIGIN) as ws:
        ws.receive_json()
        resp = env.client.post(f"/api/links/{p.id}/revoke", headers={"X-CSRF-Token": csrf})
        assert resp.status_code == 200 and resp.json()["active"] is False
        with pytest.raises(WebSocketDisconnect) as info:
            _until(ws, lambda m: False)
    assert info.value.code == 4003


def test_logout_closes_the_clinician_websocket(env: Env) -> None:
    csrf = env.login()
    with env.client.websocket_connect("/ws/clinician", headers=ORIGIN) as ws:
        ws.receive_json()
        env.client.post("/logout", data={"csrf_token": csrf}, follow_redirects=False)
        with pytest.raises(WebSocketDisconnect) as info:
            _until(ws, lambda m: False)
    assert info.value.code == 4001


@pytest.mark.timeout(30)
def test_client_that_never_answers_pings_is_closed(make_env) -> None:
    env = make_env(ws_ping_interval_s=0.05, ws_ping_timeout_s=0.3)
    o = env.observer_link()
    pings = 0
    with env.client.websocket_connect(f"/ws/observer/{o.token}", headers=ORIGIN) as ws:
        ws.receive_json()
        with pytest.raises(WebSocketDisconnect) as info:
            while True:
                pings += ws.receive_json()["type"] == "ping"
    assert info.value.code == 4000 and pings >= 2


@pytest.mark.timeout(30)
def test_client_that_answers_pings_stays(make_env) -> None:
    env = make_env(ws_ping_interval_s=0.02, ws_ping_timeout_s=0.3)
    o = env.observer_link()
    with env.client.websocket_connect(f"/ws/observer/{o.token}", headers=ORIGIN) as ws:
        ws.receive_json()
        for _ in range(40):  # 40 pings = 0.8 s, well past the timeout
            ping = _until(ws, lambda m: m["type"] == "ping")
            ws.send_json({"type": "pong", "id": ping["id"]})
        env.svc.hub.publish("events", make_event("still here", None, None, {}))
        assert _until(ws, lambda m: m["type"] == "events")["data"]["kind"] == "still here"


def test_engine_refusals_of_virtual_emg_are_reported_once_per_second(env: Env) -> None:
    env.engine.open("S1")
    env.engine.refuse_virtual = True
    p = env.participant_link()
    with env.client.websocket_connect(f"/ws/participant/{p.token}", headers=ORIGIN) as ws:
        ws.receive_json()
        for i in range(20):
            ws.send_json({"type": "virtual_emg", "wrist": 0, "cocontraction": 0, "seq": i})
        ws.send_json({"type": "ping", "id": "end"})
        msgs = []
        while (m := ws.receive_json())["type"] != "pong":
            msgs.append(m)
    errors = [m for m in msgs if m["type"] == "error"]
    assert len(errors) == 1 and errors[0]["code"] == "not_accepted"


def test_participant_receives_only_its_session(env: Env) -> None:
    p = env.participant_link("S1")
    with env.client.websocket_connect(f"/ws/participant/{p.token}", headers=ORIGIN) as ws:
        ws.receive_json()
        frame = StateFrame(t_s=1.0, seq=1, session_id="S2", phase="block", q_f_deg=99.0)
        env.svc.hub.publish("state", frame)
        env.svc.hub.publish("events", make_event("success", 1.0, "S2", {}))
        env.svc.hub.publish("events", make_event("success", 1.0, "S1", {"method": "M"}))
        msg = _until(ws, lambda m: m["type"] in ("events", "state"))
    assert msg["type"] == "events" and msg["data"]["kind"] == "success"
    assert msg["data"]["session_id"] == "S1" and "method" not in msg["data"]


@pytest.mark.timeout(30)
def test_expired_session_closes_the_clinician_websocket(make_env) -> None:
    env = make_env(ws_ping_interval_s=0.05, ws_ping_timeout_s=10.0)
    env.login()
    with env.client.websocket_connect("/ws/clinician", headers=ORIGIN) as ws:
        ws.receive_json()
        env.wall.advance(env.svc.settings.session_max_s + 1)
        with pytest.raises(WebSocketDisconnect) as info:
            while True:
                msg = ws.receive_json()
                if msg["type"] == "ping":
                    ws.send_json({"type": "pong", "id": msg["id"]})
    assert info.value.code == 4001


def test_the_participant_page_acknowledges_the_task_for_its_own_session(env: Env) -> None:
    """``{"type": "task_shown", "trial": n}`` from the task page becomes the engine's
    TaskShown command on the page's own session (trials wait for it); observers may not."""
    env.engine.open("S1")
    p = env.participant_link()
    with env.client.websocket_connect(f"/ws/participant/{p.token}", headers=ORIGIN) as ws:
        ws.receive_json()
        ws.send_json({"type": "task_shown", "id": "a1", "trial": 2})
        result = _until(ws, lambda m: m["type"] == "result" and m.get("id") == "a1")
    assert result["ok"] is True
    ((cmd, role),) = env.engine.handled
    assert (cmd.type, cmd.trial_index, cmd.session_id, role) == (
        "task_shown",
        2,
        "S1",
        "participant",
    )
    o = env.observer_link("S1")
    with env.client.websocket_connect(f"/ws/observer/{o.token}", headers=ORIGIN) as ws:
        ws.receive_json()
        ws.send_json({"type": "task_shown", "id": "o1", "trial": 2})
        err = _until(ws, lambda m: m["type"] == "error")
    assert err["code"] == "forbidden" and len(env.engine.handled) == 1


def test_the_participant_page_reports_its_screen(env: Env) -> None:
    env.engine.open("S1")
    p = env.participant_link()
    screen = {"width_px": 1280, "height_px": 720, "px_per_deg": 7.0, "scale": 0.7}
    with env.client.websocket_connect(f"/ws/participant/{p.token}", headers=ORIGIN) as ws:
        ws.receive_json()
        ws.send_json({"type": "screen", **screen, "targets_visible": True})
        ws.send_json({"type": "screen", **screen, "scale": -1, "targets_visible": True})
        err = _until(ws, lambda m: m["type"] == "error")
    assert err["code"] == "invalid" and "scale" in err["message"]
    ((cmd, role),) = env.engine.handled
    assert (cmd.type, cmd.session_id, role, cmd.scale) == (
        "screen_report",
        "S1",
        "participant",
        0.7,
    )


def test_a_reloaded_pages_mouse_input_is_taken_though_it_counts_from_zero(env: Env) -> None:
    """The source drops a message whose seq is not above the last it took; a reloaded
    page (a new socket) counts from 0 again, and its input must reach the source."""
    env.engine.open("S1")
    p = env.participant_link()
    for _page in range(2):  # the page, then the same page reloaded
        with env.client.websocket_connect(f"/ws/participant/{p.token}", headers=ORIGIN) as ws:
            ws.receive_json()
            for i in (0, 1, 2, 1):  # the last one is stale on this connection
                ws.send_json({"type": "virtual_emg", "wrist": 0, "cocontraction": 0, "seq": i})
            ws.send_json({"type": "ping", "id": "end"})
            _until(ws, lambda m: m["type"] == "pong")
    seqs = [m.seq for _, m in env.engine.virtual]
    assert len(seqs) == 6 and seqs == sorted(set(seqs))  # increasing across both sockets
