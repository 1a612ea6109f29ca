"""Serves viser's 3D view to remote observers behind their token.

Viser has no authentication, so it listens on 127.0.0.1 only and observers never
talk to its port. This router serves viser's client page under a token path
and relays the websocket at the same path:

    GET  <prefix>/               viser's client page (fetched from viser)
    GET  <prefix>                307 to <prefix>/ (relative files resolve inside it)
    GET  <prefix>/<file>         any other file of viser's client
    WS   <prefix>                relayed to ws://127.0.0.1:<viser port>/

This works because viser's client opens its websocket at the page's own URL
(path kept, query dropped, trailing slash removed; `?websocket=` overrides it).

Every request calls `authorize(token)` first (403 if false). The websocket also
requires an `Origin` whose host and port equal the request's `Host` (browsers
always send it; a page on another site cannot then use an observer's link).
Refused handshakes are closed before accept, which the client sees as HTTP 403.

With `admit`, the server also decides per websocket whether it may open now
(connection caps, the link's session scope) and keeps a `RelayLease` on it, by
which it can end the relay later (revocation, expiry, another session's data).
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable

from fastapi import APIRouter, Request, WebSocket
from starlette.responses import RedirectResponse, Response

from ._http_relay import VISER_HOST, VISER_PAGE_CSP, fetch_viser_file, safe_asset_path
from ._origin import origin_matches_host
from ._ws_relay import DEFAULT_CLIENT_MESSAGE_TYPES, RelayLease, relay_websocket

__all__ = ["DEFAULT_PREFIX", "VISER_PAGE_CSP", "RelayAdmit", "RelayLease", "viser_relay_router"]

# admit(token) -> a lease on the new relay, or the close code to refuse it with.
RelayAdmit = Callable[[str], Awaitable["RelayLease | int"]]

DEFAULT_PREFIX = "/observe/{token}/3d"
CLOSE_POLICY_VIOLATION = 1008
CLOSE_TRY_AGAIN_LATER = 1013


def _forbidden() -> Response:
    return Response("forbidden", status_code=403, media_type="text/plain")


def _unavailable() -> Response:
    return Response("3D view not running", status_code=503, media_type="text/plain")


def viser_relay_router(
    get_viser_port: Callable[[], int | None],
    authorize: Callable[[str], bool],
    prefix: str = DEFAULT_PREFIX,
    *,
    client_message_types: frozenset[str] = DEFAULT_CLIENT_MESSAGE_TYPES,
    timeout_s: float = 5.0,
    admit: RelayAdmit | None = None,
) -> APIRouter:
    """Router relaying viser's page and websocket under `prefix` (must contain {token}).

    Args:
        get_viser_port: current viser loopback port, or None if the view is not running
            (HTTP 503; websocket refused with 1013).
        authorize: True if the token may watch; called on every request.
        client_message_types: viser message types an observer may send (default: camera).
        timeout_s: connect/read timeout towards viser [s].
        admit: per websocket, after the token and Origin checks: a `RelayLease`
            (released when the relay ends, see `_ws_relay`) or a close code.
    """
    if "{token}" not in prefix or not prefix.startswith("/") or prefix.endswith("/"):
        raise ValueError(
            f"prefix: must start with '/', contain '{{token}}', no trailing '/': {prefix!r}"
        )
    router = APIRouter(prefix=prefix)

    async def _serve(token: str, asset_path: str) -> Response:
        if not authorize(token):
            return _forbidden()
        if not safe_asset_path(asset_path):
            return Response("not found", status_code=404, media_type="text/plain")
        port = get_viser_port()
        if port is None:
            return _unavailable()
        return await fetch_viser_file(port, asset_path, timeout_s)

    @router.get("", include_in_schema=False)
    async def page_without_slash(token: str, request: Request) -> Response:
        if not authorize(token):
            return _forbidden()
        # Relative Location: correct behind a proxy that rewrites the host.
        last = request.url.path.rstrip("/").rsplit("/", 1)[-1]
        query = f"?{request.url.query}" if request.url.query else ""
        return RedirectResponse(f"{last}/{query}", status_code=307)

    @router.get("/", include_in_schema=False)
    async def page(token: str) -> Response:
        return await _serve(token, "")

    @router.get("/{asset_path:path}", include_in_schema=False)
    async def asset(token: str, asset_path: str) -> Response:
        return await _serve(token, asset_path)

    async def _relay(websocket: WebSocket, token: str) -> None:
        if not authorize(token) or not origin_matches_host(
            websocket.headers.get("origin"), websocket.headers.get("host")
        ):
            await websocket.close(code=CLOSE_POLICY_VIOLATION)
            return
        port = get_viser_port()
        if port is None:
            await websocket.close(code=CLOSE_TRY_AGAIN_LATER)
            return
        lease: RelayLease | None = None
        if admit is not None:
            granted = await admit(token)
            if isinstance(granted, int):
                await websocket.close(code=granted)
                return
            lease = granted
        try:
            await relay_websocket(
                websocket, f"ws://{VISER_HOST}:{port}/", client_message_types, timeout_s, lease
            )
        finally:
            if lease is not None:
                lease.close(lease.close_code or 1000)  # also ends the server's hold on it

    router.add_api_websocket_route("", _relay)
    router.add_api_websocket_route("/", _relay)
    return router
