"""Websocket endpoints: ``/ws/clinician``, ``/ws/participant/<token>``, ``/ws/observer/<token>``.

Per connection (see docs/api.md for the protocol):

1. the handshake is refused (closed before accept: HTTP 403 to the client)
   unless the ``Origin`` is the server's own and the credential is valid: the
   session cookie (clinician), a confirmed participant link, an observer link;
2. the client gets ``{"type": "snapshot", "seq": {...}, "data": ...}`` (the
   engine's full state as its role may see it), then the live topics;
3. the server sends ``ping`` every ``ws_ping_interval_s``; a client that has not
   answered with ``pong`` for ``ws_ping_timeout_s`` is closed (4000), and so is one
   whose credential expired or was withdrawn meanwhile (4001; a revocation from the
   dashboard closes at once with 4003);
4. every inbound frame is validated (``_messages``); a bad one gets an ``error``
   message to that client only, and the connection stays open.

What a connection does with its inbound messages, and its ping loop, are
``_ws_conn.Connection``'s; here: the handshake, the connection's lifetime, the routes.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable

from fastapi import APIRouter, WebSocket

from server.api._admission import ConnectionCaps, admits
from server.api._channel import Channel
from server.api._deps import LinkInvalidError, link_for
from server.api._links import Link
from server.api._security import origin_allowed
from server.api._services import Services
from server.api._views import full_view, participant_snapshot, participant_view, scoped_snapshot
from server.api._websessions import COOKIE_NAME
from server.api._ws_conn import Connection
from server.runtime.commands import Role
from server.runtime.ports import JsonObject

_log = logging.getLogger(__name__)
router = APIRouter()

CLOSE_POLICY = 1008
CLOSE_TRY_LATER = 1013


async def _refuse(ws: WebSocket, code: int = CLOSE_POLICY) -> None:
    await ws.close(code=code)


async def _serve(
    ws: WebSocket,
    svc: Services,
    role: Role,
    key: str,
    session_id: str | None,
    snapshot: Callable[[], JsonObject],
    still_valid: Callable[[], bool],
    *,
    reserved: bool = False,
) -> None:
    settings = svc.settings
    if not admits(connection_caps(svc), svc.hub.connections(), role.value, key, reserved=reserved):
        await _refuse(ws, CLOSE_TRY_LATER)
        return
    view = participant_view(session_id) if role is Role.PARTICIPANT else full_view(session_id)
    channel = Channel(
        ws.send_text,
        view,
        role=role.value,
        key=key,
        queue_max=settings.ws_queue_max,
        reserved=reserved,
    )
    # Counted from here on (before the accept's await), so concurrent handshakes
    # cannot all pass the cap check before any of them is registered.
    svc.hub.add(channel)
    try:
        await ws.accept()
    except BaseException:
        svc.hub.remove(channel)
        raise
    closed = asyncio.Event()
    channel.on_close = lambda _code: closed.set()
    # Registered first, then the snapshot: nothing published after it is missed.
    conn = Connection(svc, ws, channel, role, session_id, still_valid)
    tasks: list[asyncio.Task[object]] = []
    try:
        try:
            data = snapshot()
        except Exception:  # a snapshot failure must not kill the connection
            _log.exception("snapshot failed")
            data = {"open": False, "phase": "unknown"}
        channel.control(
            {"type": "snapshot", "seq": svc.hub.seqs(), "role": role.value, "data": data}
        )
        tasks = [
            asyncio.create_task(channel.run()),
            asyncio.create_task(conn.receive_loop()),
            asyncio.create_task(conn.ping_loop()),
            asyncio.create_task(closed.wait()),
        ]
        done, _ = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        for t in done:
            exc = None if t.cancelled() else t.exception()
            if exc is not None and not _is_disconnect(exc):
                _log.warning("websocket %s ended: %r", role.value, exc)
    finally:
        svc.hub.remove(channel)
        channel.close(channel.close_code or 1000)
        for t in tasks:
            t.cancel()
        for t in tasks:
            with contextlib.suppress(BaseException):
                await t
        with contextlib.suppress(Exception):
            async with asyncio.timeout(2.0):
                await ws.close(code=channel.close_code or 1000)


def connection_caps(svc: Services) -> ConnectionCaps:
    s = svc.settings
    return ConnectionCaps(
        unreserved=s.ws_max_clients, observers=s.ws_max_observers, per_link=s.ws_max_per_link
    )


def _is_disconnect(exc: BaseException) -> bool:
    name = type(exc).__name__
    return name in ("WebSocketDisconnect", "ConnectionClosed", "ClientDisconnected") or isinstance(
        exc, ConnectionError | RuntimeError
    )


def _svc(ws: WebSocket) -> Services:
    svc: Services = ws.app.state.services
    return svc


def _origin_ok(ws: WebSocket, svc: Services) -> bool:
    return origin_allowed(
        ws.headers.get("origin"), ws.headers.get("host"), svc.settings.allowed_origins
    )


@router.websocket("/ws/clinician")
async def clinician_ws(ws: WebSocket) -> None:
    svc = _svc(ws)
    session = svc.web_sessions.lookup(ws.cookies.get(COOKIE_NAME))
    if not _origin_ok(ws, svc) or session is None or svc.accounts.must_change(session.user):
        await _refuse(ws)  # a one-time password must be changed first (/password)
        return
    cookie = ws.cookies.get(COOKIE_NAME)
    await _serve(
        ws,
        svc,
        Role.CLINICIAN,
        session.key,
        None,
        lambda: svc.engine.snapshot(None).to_wire(),
        lambda: svc.web_sessions.lookup(cookie) is not None,
        reserved=True,
    )


def _active_link(svc: Services, token: str, role: str) -> Link | None:
    """The active link of ``token`` for ``role``, or None (unknown, revoked, expired)."""
    try:
        return link_for(svc, token, role)
    except LinkInvalidError:
        return None


def _link_valid(svc: Services, token: str, role: str) -> Callable[[], bool]:
    return lambda: _active_link(svc, token, role) is not None


@router.websocket("/ws/participant/{token}")
async def participant_ws(ws: WebSocket, token: str) -> None:
    svc = _svc(ws)
    link = _active_link(svc, token, "participant")
    if not _origin_ok(ws, svc) or link is None or link.confirmed_utc is None:
        await _refuse(ws)
        return
    sid = link.session_id
    assert sid is not None
    await _serve(
        ws,
        svc,
        Role.PARTICIPANT,
        link.token,
        sid,
        lambda: participant_snapshot(svc.engine.snapshot(sid), sid),
        _link_valid(svc, link.token, "participant"),
        reserved=session_is_open(svc, sid),
    )


def session_is_open(svc: Services, session_id: str) -> bool:
    """True if ``session_id`` is the engine's open session (a failing engine: False)."""
    try:
        return svc.engine.snapshot(session_id).open
    except Exception:
        _log.exception("snapshot failed")
        return False


@router.websocket("/ws/observer/{token}")
async def observer_ws(ws: WebSocket, token: str) -> None:
    svc = _svc(ws)
    link = _active_link(svc, token, "observer")
    if not _origin_ok(ws, svc) or link is None:
        await _refuse(ws)
        return
    sid = link.session_id
    await _serve(
        ws,
        svc,
        Role.OBSERVER,
        link.token,
        sid,
        lambda: scoped_snapshot(svc.engine.snapshot(sid), sid),
        _link_valid(svc, link.token, "observer"),
    )
