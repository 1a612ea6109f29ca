"""The server's hold on the observers' 3D relays (``server.viz.relay``'s ``admit`` hook).

The token was once checked at the handshake only, so a revoked link kept its 3D view
streaming, a link tied to session A watched session B, and relays counted against no
cap. Now every relay websocket

- is admitted like an observer websocket (``_admission``: the observers' cap and the
  link's cap; relays and websockets of a link count together);
- is refused while a link tied to one session does not see that session open, and
  ends (4001) as soon as the hub sees another session's frames or session messages
  (the relay asks ``in_scope`` before every frame it forwards);
- is registered in the hub, so revoking the link closes it with the link's
  websockets (4003, ``close_where``);
- re-checks its link every ``ws_ping_interval_s`` like the websockets do, so a link
  that stops being valid by other means (its session deleted, revoked by another
  process) closes it too (4001).
"""

from __future__ import annotations

import asyncio
import contextlib

from starlette.concurrency import run_in_threadpool

from server.api._admission import admits
from server.api._deps import LinkInvalidError, link_for
from server.api._services import Services
from server.api._ws import CLOSE_TRY_LATER, connection_caps, session_is_open
from server.api._ws_conn import CLOSE_CREDENTIAL_GONE
from server.viz.relay import RelayAdmit

CLOSE_POLICY = 1008


class RelayHold:
    """One relayed 3D-view websocket as the hub sees it (an observer connection)."""

    role = "observer"
    reserved = False

    def __init__(self, svc: Services, token: str, session_id: str | None) -> None:
        self._svc = svc
        self.key = token
        self.session_id = session_id
        self.stop = asyncio.Event()
        self.close_code: int | None = None
        self._watch: asyncio.Task[None] | None = None

    def in_scope(self) -> bool:
        """False once the hub has seen data of a session other than the link's."""
        if self.session_id is None:
            return True
        current = self._svc.hub.last_session_id
        return current is None or current == self.session_id

    def close(self, code: int) -> None:
        """End the relay with ``code`` (first code wins) and let go of it; idempotent."""
        if self.close_code is None:
            self.close_code = code
        self.stop.set()
        self._svc.hub.remove_relay(self)
        if self._watch is not None and self._watch is not _current_task():
            self._watch.cancel()

    def start_watch(self) -> None:
        self._watch = asyncio.get_running_loop().create_task(self._recheck())

    async def _recheck(self) -> None:
        interval_s = self._svc.settings.ws_ping_interval_s
        while not self.stop.is_set():
            await asyncio.sleep(interval_s)
            if not self.in_scope() or not await run_in_threadpool(
                _still_valid, self._svc, self.key
            ):
                self.close(CLOSE_CREDENTIAL_GONE)
                return


def _current_task() -> asyncio.Task[object] | None:
    with contextlib.suppress(RuntimeError):
        return asyncio.current_task()
    return None


def _still_valid(svc: Services, token: str) -> bool:
    try:
        link_for(svc, token, "observer")
    except LinkInvalidError:
        return False
    return True


def relay_admission(svc: Services) -> RelayAdmit:
    """The ``admit`` hook of the viser relay for this server's services."""

    async def admit(token: str) -> RelayHold | int:
        try:
            link = await run_in_threadpool(link_for, svc, token, "observer")
        except LinkInvalidError:
            return CLOSE_POLICY
        scope = link.session_id
        if scope is not None and not session_is_open(svc, scope):
            return CLOSE_TRY_LATER  # the view shows another session (or none) now
        if not admits(
            connection_caps(svc), svc.hub.connections(), "observer", token, reserved=False
        ):
            return CLOSE_TRY_LATER
        hold = RelayHold(svc, token, scope)
        svc.hub.add_relay(hold)
        hold.start_watch()
        return hold

    return admit
