"""Connection floods, revocation of live connections and the scope of observer links.

Issue 13, items 3, 4 and 6, and "3D relay connections count against the caps". A real
uvicorn on loopback, the real viser scene (``ObserverScene``, driven by hand:
``autostart=False``) behind the relay, the ``websockets`` client. Closing is waited
for with a generous bound, never slept for; assertions are on close codes and counts.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import Iterator
from typing import Any

import pytest
import websockets
from websockets.asyncio.client import ClientConnection

from server.dynamics import puma560
from server.viz.scene import ObserverScene
from tests.viz._wire import VISER_SUBPROTOCOL, has_replay_done, recv_frames_until

from .conftest import Live

CLOSE_WAIT_S = 15.0  # generous: a loaded 2-core machine, yet a hang still fails


@pytest.fixture(scope="module")
def scene() -> Iterator[ObserverScene]:
    with ObserverScene(puma560(), autostart=False) as s:
        yield s


async def _ws(live: Live, path: str, **kw: Any) -> ClientConnection:
    return await websockets.connect(f"{live.ws_base}{path}", origin=live.origin, **kw)


async def _relay(live: Live, token: str) -> ClientConnection:
    ws = await _ws(live, f"/observe/{token}/3d", subprotocols=[VISER_SUBPROTOCOL])
    await recv_frames_until(ws, has_replay_done, timeout_s=CLOSE_WAIT_S)
    return ws


async def _refused(live: Live, path: str, **kw: Any) -> bool:
    """True if the handshake is refused (HTTP 403 before accept)."""
    try:
        ws = await _ws(live, path, **kw)
    except websockets.exceptions.InvalidStatus as exc:
        return exc.response.status_code == 403
    await ws.close()
    return False


async def _closed_code(ws: ClientConnection, timeout_s: float = CLOSE_WAIT_S) -> int | None:
    """Read (and drop) frames until the server closes; the close code."""
    return (await _drain_until_closed(ws, timeout_s))[0]


async def _drain_until_closed(
    ws: ClientConnection, timeout_s: float = CLOSE_WAIT_S
) -> tuple[int | None, int]:
    """Read frames until the server closes: (close code, frames received meanwhile)."""
    received = 0

    async def drain() -> None:
        nonlocal received
        try:
            while True:
                await ws.recv()
                received += 1
        except websockets.exceptions.ConnectionClosed:
            return

    await asyncio.wait_for(drain(), timeout_s)
    return ws.close_code, received


def _session_message(session_id: str) -> Any:
    """A "session" message of ``session_id`` as the runtime publishes it (typed payloads
    where the runtime has them, else the plain dict it used to publish)."""
    try:
        from server.runtime.payloads import SessionInfo  # type: ignore[import-not-found]
    except ImportError:
        return {"session_id": session_id, "phase": "ready"}
    return SessionInfo(session_id=session_id, phase="ready")


def _clinician_cookie(live: Live) -> tuple[str, str]:
    """Log in over HTTP; (cookie header value, CSRF token)."""
    with live.client() as c:
        csrf = live.login(c)
        return f"il_session={c.cookies['il_session']}", csrf


@pytest.mark.timeout(60)
def test_observer_flood_leaves_room_for_clinician_and_participant(make_live: Any) -> None:
    """Item 3: observers fill their caps (per link, then overall); the clinician and
    the open session's participant still connect; a participant of a session that is
    not open counts like anyone else."""
    live = make_live(ws_max_clients=4, ws_max_observers=4, ws_max_per_link=2)
    live.engine.open("S1")
    links = [live.svc.links.create("observer", None).token for _ in range(3)]
    part = live.svc.links.create("participant", "S1")
    live.svc.links.confirm(part.token)
    other = live.svc.links.create("participant", "S2")
    live.svc.links.confirm(other.token)
    cookie, _ = _clinician_cookie(live)

    async def main() -> None:
        held = [await _ws(live, f"/ws/observer/{links[0]}") for _ in range(2)]
        assert await _refused(live, f"/ws/observer/{links[0]}")  # the link's own cap
        held += [await _ws(live, f"/ws/observer/{links[1]}") for _ in range(2)]
        assert await _refused(live, f"/ws/observer/{links[2]}")  # all observers' cap
        assert await _refused(live, f"/ws/participant/{other.token}")  # not the open one
        clinician = await _ws(live, "/ws/clinician", additional_headers={"Cookie": cookie})
        participant = await _ws(live, f"/ws/participant/{part.token}")
        for ws in (clinician, participant):
            assert json.loads(await asyncio.wait_for(ws.recv(), CLOSE_WAIT_S))["type"] == (
                "snapshot"
            )
        for ws in (*held, clinician, participant):
            await ws.close()

    asyncio.run(main())


@pytest.mark.timeout(60)
def test_relay_connections_count_against_the_caps(make_live: Any, scene: ObserverScene) -> None:
    """A 3D relay is an observer connection: it counts against the link's cap."""
    live = make_live(scene=scene, ws_max_per_link=2, ws_max_observers=8)
    token = live.svc.links.create("observer", None).token

    async def main() -> None:
        a = await _relay(live, token)
        b = await _ws(live, f"/ws/observer/{token}")
        assert await _refused(live, f"/observe/{token}/3d", subprotocols=[VISER_SUBPROTOCOL])
        assert await _refused(live, f"/ws/observer/{token}")
        await a.close()
        await b.close()

    asyncio.run(main())


@pytest.mark.timeout(60)
def test_revoking_a_link_closes_its_relay_and_websocket(
    make_live: Any, scene: ObserverScene
) -> None:
    """Item 4: a revoke from the dashboard closes the link's open 3D view and its
    observer websocket at once (4003), not only new handshakes."""
    live = make_live(scene=scene)
    link = live.svc.links.create("observer", None)

    async def main() -> tuple[int | None, int | None]:
        relay = await _relay(live, link.token)
        ws = await _ws(live, f"/ws/observer/{link.token}")
        loop = asyncio.get_running_loop()

        def revoke() -> int:
            with live.client() as c:
                csrf = live.login(c)
                return c.post(
                    f"/api/links/{link.id}/revoke", headers={"X-CSRF-Token": csrf}
                ).status_code

        assert await loop.run_in_executor(None, revoke) == 200
        return await _closed_code(relay), await _closed_code(ws)

    assert asyncio.run(main()) == (4003, 4003)


@pytest.mark.timeout(60)
def test_a_link_withdrawn_elsewhere_closes_its_relay(make_live: Any, scene: ObserverScene) -> None:
    """Item 4 (expiry): a link that stops being valid without the dashboard's revoke
    (here: revoked in the database directly, as another process would) is noticed by
    the relay's periodic re-check, like the websockets' ping check (4001)."""
    live = make_live(scene=scene, ws_ping_interval_s=0.05)
    link = live.svc.links.create("observer", None)

    async def main() -> int | None:
        relay = await _relay(live, link.token)
        live.svc.links.revoke(link.id)  # no hub.close_where: only the re-check can see it
        return await _closed_code(relay)

    assert asyncio.run(main()) == 4001


@pytest.mark.timeout(60)
def test_logout_closes_the_clinicians_websockets(make_live: Any) -> None:
    """Item 4 (logout): every websocket of the web session ends (4001)."""
    live = make_live()
    with live.client() as c:
        csrf = live.login(c)
        cookie = f"il_session={c.cookies['il_session']}"

        async def main() -> int | None:
            ws = await _ws(live, "/ws/clinician", additional_headers={"Cookie": cookie})
            await asyncio.wait_for(ws.recv(), CLOSE_WAIT_S)  # snapshot
            loop = asyncio.get_running_loop()
            r = await loop.run_in_executor(
                None, lambda: c.post("/logout", data={"csrf_token": csrf})
            )
            assert r.status_code in (200, 303)
            return await _closed_code(ws)

        assert asyncio.run(main()) == 4001


@pytest.mark.timeout(60)
def test_scoped_link_gets_no_3d_view_of_another_session(
    make_live: Any, scene: ObserverScene
) -> None:
    """Item 6: an observer link tied to S1 gets no relay while S2 is open, and its open
    relay ends, without forwarding a frame, when another session's data flows."""
    live = make_live(scene=scene)
    scoped = live.svc.links.create("observer", "S1").token
    live.engine.open("S2")

    async def main() -> tuple[int | None, int]:
        assert await _refused(live, f"/observe/{scoped}/3d", subprotocols=[VISER_SUBPROTOCOL])
        live.engine.open("S1")
        relay = await _relay(live, scoped)
        # The clinician opens S2: the engine publishes S2's session message, then
        # S2's plant moves the scene.
        live.engine.open("S2")
        live.svc.hub.publish("session", _session_message("S2"))
        scene.update(0.4, 0.1, 0.0, None)
        assert scene.tick(10_000.0 + scene.push_count)
        return await _drain_until_closed(relay)

    assert asyncio.run(main()) == (4001, 0)
