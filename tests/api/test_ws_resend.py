"""A command resent after its socket closed runs once (real uvicorn, ``websockets``).

The page (``web/static/js/ws.js``) sends a command again, unchanged, when its socket
closed before the answer. Here the server closes the clinician's socket while the
engine is still handling the command (the engine double waits on a gate), the client
reconnects with the same cookie and sends the same frame: it gets the command's answer,
and the engine saw the command once. Before ``server.api._replies`` the copy ran the
command a second time (and, without the copy, the answer was lost with the socket).
"""

from __future__ import annotations

import asyncio
import json
import re
from typing import Any

import httpx
import pytest
import websockets

from server.api import create_app

from ._support import PASSWORD, FakeEngine, GatedEngine, make_settings, serve, wait_until

pytestmark = pytest.mark.timeout(60)


@pytest.fixture
def live(tmp_path):
    holder: dict[str, Any] = {}

    def factory(settings, root, hub, scene) -> GatedEngine:
        engine = holder["engine"] = GatedEngine(root, "signal_check")
        return engine

    app = create_app(make_settings(tmp_path, allowed_hosts=("127.0.0.1",)), engine_factory=factory)
    svc = app.state.services
    svc.accounts.add("admin", PASSWORD)
    with serve(app) as port:
        yield svc, holder["engine"], port


async def _cookie(base: str) -> str:
    async with httpx.AsyncClient(base_url=base) as http:
        page = await http.get("/login")
        m = re.search(r'name="csrf_token" value="([^"]+)"', page.text)
        assert m is not None
        await http.post(
            "/login", data={"username": "admin", "password": PASSWORD, "csrf_token": m.group(1)}
        )
        return f"il_session={http.cookies['il_session']}"


async def _result(ws: Any, msg_id: str) -> dict:
    """The next ``result`` for ``msg_id`` (other messages skipped)."""
    while True:
        msg = json.loads(await asyncio.wait_for(ws.recv(), 20.0))
        if msg.get("type") == "result" and msg.get("id") == msg_id:
            return msg


def _frame(key: str | None) -> str:
    msg: dict[str, Any] = {"type": "command", "id": "c7", "command": {"type": "signal_check"}}
    if key is not None:
        msg["idempotency_key"] = key
    return json.dumps(msg)


def _n_checks(engine: FakeEngine) -> int:
    return sum(c.type == "signal_check" for c, _ in engine.handled)


def test_a_command_resent_after_its_socket_closed_runs_once(live) -> None:
    svc, engine, port = live
    base = f"http://127.0.0.1:{port}"
    url = f"ws://127.0.0.1:{port}/ws/clinician"
    frame = _frame("0123456789abcdef01234567-1")

    async def main() -> dict:
        cookie = await _cookie(base)
        headers = {"Cookie": cookie}
        first = await websockets.connect(url, origin=base, additional_headers=headers)
        await first.send(frame)
        assert await asyncio.to_thread(engine.entered.wait, 20.0), "command not handled"
        svc.hub.close_where(lambda c: c.role == "clinician", 1012)  # mid-command
        with pytest.raises(websockets.ConnectionClosed):
            await _result(first, "c7")  # the old socket never answers
        second = await websockets.connect(url, origin=base, additional_headers=headers)
        await second.send(frame)  # what the page does on reconnecting
        engine.gate.set()
        answer = await _result(second, "c7")
        # And once more after it finished: the stored answer.
        await second.send(frame)
        again = await _result(second, "c7")
        await second.close()
        assert again == answer
        return answer

    answer = asyncio.run(main())
    assert answer["ok"] is True and answer["message"] == "signal_check done"
    assert wait_until(lambda: _n_checks(engine) >= 1)
    assert _n_checks(engine) == 1
    assert svc.replies.replayed == 2


def test_a_command_without_a_key_runs_each_time(live) -> None:
    """Clients that do not ask for it (tools, the fuzzing suite) keep today's meaning."""
    svc, engine, port = live
    base = f"http://127.0.0.1:{port}"
    engine.gate.set()

    async def main() -> None:
        headers = {"Cookie": await _cookie(base)}
        async with websockets.connect(
            f"ws://127.0.0.1:{port}/ws/clinician", origin=base, additional_headers=headers
        ) as ws:
            for _ in range(2):
                await ws.send(_frame(None))
                assert (await _result(ws, "c7"))["ok"] is True

    asyncio.run(main())
    assert _n_checks(engine) == 2 and svc.replies.replayed == 0


@pytest.mark.parametrize("key", ["c1", "short-key", "x" * 65, "spaces are not allowed here"])
def test_a_key_that_is_not_one_is_refused_by_name(live, key: str) -> None:
    _, engine, port = live
    base = f"http://127.0.0.1:{port}"

    async def main() -> dict:
        headers = {"Cookie": await _cookie(base)}
        async with websockets.connect(
            f"ws://127.0.0.1:{port}/ws/clinician", origin=base, additional_headers=headers
        ) as ws:
            await ws.send(_frame(key))
            while True:
                msg = json.loads(await asyncio.wait_for(ws.recv(), 20.0))
                if msg.get("type") == "error":
                    return msg

    err = asyncio.run(main())
    assert "idempotency_key" in err["message"]
    assert _n_checks(engine) == 0
