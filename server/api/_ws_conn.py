"""One accepted websocket (``server.api._ws``): what it does with each inbound message
(validated by ``_messages``) and its liveness.

- commands go to the engine as the connection's role may send them (a participant's
  act on its own session only; its results carry no engine text);
- ``virtual_emg`` (mouse control) goes to the keyboard/mouse source, renumbered (below);
- a questionnaire's answers are stored through ``_questionnaires.submit``;
- the ping loop closes a client that stopped answering (4000) or whose credential
  expired or was withdrawn since the handshake (4001).
"""

from __future__ import annotations

import asyncio
import itertools
import logging
import time
from collections.abc import Callable
from typing import Any

from fastapi import WebSocket
from pydantic import ValidationError
from starlette.concurrency import run_in_threadpool

from server.acquisition.keyboard import VirtualEmgInput
from server.api._channel import Channel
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
from server.api._services import Services
from server.runtime.commands import Role, ScreenReport, TaskShown, is_allowed, parse_command

__all__ = ["CLOSE_CREDENTIAL_GONE", "CLOSE_PING_TIMEOUT", "Connection"]

_log = logging.getLogger(__name__)

CLOSE_PING_TIMEOUT = 4000
CLOSE_CREDENTIAL_GONE = 4001  # session expired / logged out, or link no longer valid
_ERROR_INTERVAL_S = 1.0  # repeated engine refusals of virtual_emg: one error per second
# The source drops a virtual_emg message whose ``seq`` is not above the last one it
# took; a reloaded page counts from 0 again, so its input was dropped until it caught
# up with the old page's count (minutes of mouse input lost, a lost source never
# reconnected). Each connection's messages are therefore renumbered from this one
# increasing count; the page's own ``seq`` still drops its stale messages.
_VEMG_SEQ = itertools.count(1)


class Connection:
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

        async def run() -> dict[str, Any]:
            result = await run_in_threadpool(self.svc.engine.handle, cmd, self.role)
            if self.role is Role.PARTICIPANT:  # engine texts may name other sessions, paths
                return participant_result(None, result)
            return {"type": "result", "id": None, **result.model_dump(mode="json")}

        if msg.idempotency_key is None:
            answer = await run()
        else:  # a resent command runs once; its answer outlives this socket
            answer = await self.svc.replies.run(
                (self.role.value, self.channel.key), msg.idempotency_key, run
            )
        self.channel.control({**answer, "id": msg.id})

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
