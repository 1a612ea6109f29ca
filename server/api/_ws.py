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
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import logging
import time
from collections.abc import Callable
from typing import Any

from fastapi import APIRouter, WebSocket
from pydantic import ValidationError
from starlette.concurrency import run_in_threadpool

from server.acquisition.keyboard import VirtualEmgInput
from server.api._admission import ConnectionCaps, admits
from server.api._channel import Channel
from server.api._deps import LinkInvalidError, link_for
from server.api._links import Link
from server.api._messages import (
    CommandMsg,
    InboundError,
    PingMsg,
    PongMsg,
    QuestionnaireMsg,
    ScreenMsg,
    TaskShownMsg,
    parse_inbound,
)
from server.api._participant_errors import (
    INPUT_NOT_ACCEPTED,
    NO_SUCH_QUESTIONNAIRE,
    participant_result,
)
from server.api._questionnaires import QuestionnaireUnavailableError, submit, utc_now
from server.api._security import origin_allowed
from server.api._services import Services
from server.api._views import full_view, participant_snapshot, participant_view, scoped_snapshot
from server.api._websessions import COOKIE_NAME
from server.runtime.commands import Role, ScreenReport, TaskShown, is_allowed, parse_command
from server.runtime.ports import JsonObject

_log = logging.getLogger(__name__)
router = APIRouter()

CLOSE_POLICY = 1008
CLOSE_TRY_LATER = 1013
CLOSE_PING_TIMEOUT = 4000
CLOSE_CREDENTIAL_GONE = 4001  # session expired / logged out, or link no longer valid
_ERROR_INTERVAL_S = 1.0  # repeated engine refusals of virtual_emg: one error per second
# The source drops a virtual_emg message whose ``seq`` is not above the last one it
# took; a reloaded page counts from 0 again, so its input was dropped until it caught
# up with the old page's count (minutes of mouse input lost, a lost source never
# reconnected). Each connection's messages are therefore renumbered from this one
# increasing count; the page's own ``seq`` still drops its stale messages.
_VEMG_SEQ = itertools.count(1)


class _Conn:
    """One accepted websocket: its channel, role, scope and liveness."""

    def __init__(
        self,
        svc: Services,
        ws: WebSocket,
        channel: Channel,
        role: Role,
        session_id: str | None,
        still_valid: Callable[[], bool],
    ) -> None:
        self.svc = svc
        self.still_valid = still_valid
        self.ws = ws
        self.channel = channel
        self.role = role
        self.session_id = session_id
        self.last_pong = time.monotonic()
        self.errors_sent = 0
        self._last_vemg_error = -1e9
        self._last_page_seq = -1  # the page's own count (per connection)

    def error(self, exc: InboundError) -> None:
        self.errors_sent += 1
        self.channel.control(exc.to_client())

    async def receive_loop(self) -> None:
        max_bytes = self.svc.settings.ws_max_message_bytes
        while True:
            message = await self.ws.receive()
            if message["type"] == "websocket.disconnect":
                return
            raw = message.get("text")
            if raw is None:
                raw = message.get("bytes") or b""
            try:
                msg = parse_inbound(raw, self.role, max_bytes)
                await self.dispatch(msg)
            except InboundError as exc:
                self.error(exc)

    async def dispatch(self, msg: Any) -> None:
        if isinstance(msg, PongMsg):
            self.last_pong = time.monotonic()
        elif isinstance(msg, PingMsg):
            self.channel.control({"type": "pong", "id": msg.id})
        elif isinstance(msg, CommandMsg):
            await self.command(msg)
        elif isinstance(msg, VirtualEmgInput):
            self.virtual_emg(msg)
        elif isinstance(msg, QuestionnaireMsg):
            await self.questionnaire(msg)
        elif isinstance(msg, TaskShownMsg):
            await self.task_shown(msg)
        elif isinstance(msg, ScreenMsg):
            cmd = ScreenReport(session_id=self.session_id, **msg.model_dump(exclude={"type", "id"}))
            result = await run_in_threadpool(self.svc.engine.handle, cmd, self.role)
            if not result.ok and msg.id is not None:
                self.channel.control({"type": "result", "id": msg.id, "ok": False})

    async def task_shown(self, msg: TaskShownMsg) -> None:
        """The page shows the task: the engine's TaskShown command on the page's own
        session (the result says when an acknowledgement was stale)."""
        trial = msg.trial_index if msg.trial_index is not None else msg.trial
        cmd = TaskShown(session_id=self.session_id, trial_index=trial)
        result = await run_in_threadpool(self.svc.engine.handle, cmd, self.role)
        self.channel.control(participant_result(msg.id, result))

    async def command(self, msg: CommandMsg) -> None:
        kind = msg.command.get("type")
        if not isinstance(kind, str) or not is_allowed(self.role, kind):
            raise InboundError("forbidden", f"role {self.role.value} may not send {kind!r}", msg.id)
        data = dict(msg.command)
        if self.role is Role.PARTICIPANT:
            data["session_id"] = self.session_id  # a participant acts on its own session only
        try:
            cmd = parse_command(data)
        except ValidationError as exc:
            err = exc.errors()[0]
            where = ".".join(str(p) for p in err["loc"]) or "command"
            raise InboundError("invalid", f"command.{where}: {err['msg']}", msg.id) from None
        result = await run_in_threadpool(self.svc.engine.handle, cmd, self.role)
        if self.role is Role.PARTICIPANT:  # engine texts may name other sessions, paths
            self.channel.control(participant_result(msg.id, result))
            return
        self.channel.control({"type": "result", "id": msg.id, **result.model_dump(mode="json")})

    def virtual_emg(self, msg: VirtualEmgInput) -> None:
        assert self.session_id is not None
        if msg.seq <= self._last_page_seq:
            return  # stale on this connection
        self._last_page_seq = msg.seq
        msg = msg.model_copy(update={"seq": next(_VEMG_SEQ)})
        try:
            self.svc.engine.virtual_input(self.session_id, msg)
        except ValueError as exc:
            now = time.monotonic()
            if now - self._last_vemg_error >= _ERROR_INTERVAL_S:
                self._last_vemg_error = now
                _log.debug("virtual_emg not accepted: %s", exc)
                self.error(InboundError("not_accepted", INPUT_NOT_ACCEPTED))

    async def questionnaire(self, msg: QuestionnaireMsg) -> None:
        assert self.session_id is not None
        try:
            result = await run_in_threadpool(
                submit,
                self.svc,
                self.session_id,
                msg.questionnaire_id,
                msg.block_index,
                msg.occasion,
                dict(msg.answers),
                utc_now(),
            )
        except (QuestionnaireUnavailableError, FileNotFoundError):
            # Not str(exc): storage's message names the data root's path.
            raise InboundError("not_found", NO_SUCH_QUESTIONNAIRE, msg.id) from None
        self.channel.control(
            {
                "type": "result",
                "id": msg.id,
                "ok": result.ok,
                "message": result.message,
                "data": {"status": result.status, "errors": result.errors},
            }
        )

    async def ping_loop(self) -> None:
        settings = self.svc.settings
        n = 0
        while not self.channel.closed:
            await asyncio.sleep(settings.ws_ping_interval_s)
            if time.monotonic() - self.last_pong > settings.ws_ping_timeout_s:
                self.channel.close(CLOSE_PING_TIMEOUT)
                return
            # The credential may have expired or been withdrawn since the handshake.
            if not await run_in_threadpool(self.still_valid):
                self.channel.close(CLOSE_CREDENTIAL_GONE)
                return
            n += 1
            self.channel.control({"type": "ping", "id": n})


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
    conn = _Conn(svc, ws, channel, role, session_id, still_valid)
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
        snap: object = svc.engine.snapshot(session_id)
        # A JSON mapping, or a typed snapshot with an ``open`` field.
        return bool(snap.get("open") if isinstance(snap, dict) else getattr(snap, "open", False))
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
