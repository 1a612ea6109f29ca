"""Relays one observer websocket to viser's loopback port, in both directions.

Viser's client offers one subprotocol, `viser-v<version>`; viser selects it (and
closes with 1002 on a version mismatch). The relay offers upstream exactly what
the browser offered and accepts the browser with what viser selected, so the
version handshake is viser's own. Frames are relayed unchanged (viser's are
binary: zstd-compressed msgpack plus raw buffers).

Observers are read-only: from the browser only message types in
`allowed_types` (default: the camera pose, which viser needs to count a client
as connected) are forwarded; everything else (GUI edits, file uploads and, most
importantly, `ShareUrlRequest`, which would make viser open a public tunnel that
bypasses our token) is dropped.

Backpressure: each direction awaits its send before reading the next frame, so a
slow observer slows only its own upstream connection; viser buffers per client.

A `RelayLease` (optional) lets the server end a relay from outside: when its
`stop` event is set (a revoked link, an expired credential) the relay closes
the browser with the lease's `close_code`, and `in_scope()` is asked before
every frame goes to the browser (False: the frame is not sent and the relay
ends), so a link tied to one session never receives another session's frames.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from typing import Protocol

import msgspec
import websockets
from starlette.websockets import WebSocket, WebSocketState
from websockets.asyncio.client import ClientConnection
from websockets.typing import Subprotocol

DEFAULT_CLIENT_MESSAGE_TYPES = frozenset({"ViewerCameraMessage"})
UPSTREAM_MAX_FRAME_BYTES = 64 * 1024 * 1024  # viser itself accepts up to 50 MB
CLOSE_TRY_AGAIN_LATER = 1013
CLOSE_INTERNAL_ERROR = 1011

_log = logging.getLogger(__name__)


class RelayLease(Protocol):
    """The server's hold on one relayed connection (see the module docstring)."""

    @property
    def stop(self) -> asyncio.Event: ...

    @property
    def close_code(self) -> int | None: ...

    def in_scope(self) -> bool: ...

    def close(self, code: int) -> None: ...


CLOSE_OUT_OF_SCOPE = 4001  # the link no longer covers what is shown


class _Typed(msgspec.Struct):
    type: str


_type_decoder = msgspec.msgpack.Decoder(_Typed)


def client_message_allowed(data: bytes, allowed_types: frozenset[str]) -> bool:
    """True if `data` is a msgpack map whose "type" is in `allowed_types`."""
    try:
        return _type_decoder.decode(data).type in allowed_types
    except (msgspec.DecodeError, msgspec.ValidationError):
        return False


async def _pump_down(
    upstream: ClientConnection, websocket: WebSocket, lease: RelayLease | None
) -> None:
    """viser -> browser, until viser closes (or the lease's scope no longer holds)."""
    with contextlib.suppress(websockets.exceptions.ConnectionClosed):
        async for message in upstream:
            if lease is not None and not lease.in_scope():
                lease.close(CLOSE_OUT_OF_SCOPE)
                return
            if isinstance(message, bytes):
                await websocket.send_bytes(message)
            else:
                await websocket.send_text(message)


async def _pump_up(
    websocket: WebSocket, upstream: ClientConnection, allowed_types: frozenset[str]
) -> None:
    """browser -> viser (filtered), until the browser leaves."""
    while True:
        message = await websocket.receive()
        if message["type"] == "websocket.disconnect":
            return
        data = message.get("bytes")
        if data is not None and client_message_allowed(data, allowed_types):
            await upstream.send(data)
        else:
            _log.debug("observer relay: dropped a client frame")


def _close_code(upstream: ClientConnection) -> int:
    code = upstream.close_code
    # 1005/1006/1015 are reserved: never sent in a close frame.
    if code is None or code in (1005, 1006, 1015) or not 1000 <= code <= 4999:
        return CLOSE_INTERNAL_ERROR
    return code


async def relay_websocket(
    websocket: WebSocket,
    upstream_url: str,
    allowed_types: frozenset[str] = DEFAULT_CLIENT_MESSAGE_TYPES,
    open_timeout_s: float = 5.0,
    lease: RelayLease | None = None,
) -> None:
    """Connect to `upstream_url`, accept `websocket` and relay until either side ends.

    If viser cannot be reached, the handshake is refused (close 1013 before
    accept; the browser sees HTTP 403 and viser's client retries).
    """
    offered = [Subprotocol(p) for p in websocket.scope.get("subprotocols", [])]
    try:
        upstream = await websockets.connect(
            upstream_url,
            subprotocols=offered or None,
            compression=None,
            max_size=UPSTREAM_MAX_FRAME_BYTES,
            open_timeout=open_timeout_s,
        )
    except (OSError, TimeoutError, websockets.exceptions.WebSocketException) as exc:
        _log.warning("observer relay: viser unreachable at %s: %s", upstream_url, exc)
        await websocket.close(code=CLOSE_TRY_AGAIN_LATER)
        return
    try:
        await websocket.accept(subprotocol=upstream.subprotocol)
        tasks = {
            asyncio.create_task(_pump_down(upstream, websocket, lease)),
            asyncio.create_task(_pump_up(websocket, upstream, allowed_types)),
        }
        if lease is not None:
            tasks.add(asyncio.create_task(lease.stop.wait()))
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for task in tasks:
                task.cancel()
            results = await asyncio.gather(*tasks, return_exceptions=True)
        for result in results:
            if isinstance(result, Exception) and not isinstance(
                result, websockets.exceptions.ConnectionClosed
            ):
                _log.debug("observer relay: pump ended with %r", result)
    finally:
        await upstream.close()
        if (
            websocket.client_state == WebSocketState.CONNECTED
            and websocket.application_state == WebSocketState.CONNECTED
        ):
            code = lease.close_code if lease is not None else None
            with contextlib.suppress(RuntimeError, OSError):
                await websocket.close(code=code or _close_code(upstream))
