"""Security helpers: Origin checks, signed CSRF tokens, security headers (ASGI middleware).

Headers on every HTTP response (unless the route set its own):

- ``Content-Security-Policy``: only our own scripts, styles, images and
  connections; no inline script; no framing (``frame-ancestors 'none'``), except
  viser's page under ``/observe/<token>/3d/`` which our observer page frames
  (``'self'``) and which needs inline styles, blob workers and WebAssembly.
- ``X-Frame-Options`` (DENY, or SAMEORIGIN for the 3D view), ``nosniff``,
  ``Referrer-Policy: no-referrer`` (token URLs never leak through Referer),
  ``Cross-Origin-Opener-Policy``, ``Permissions-Policy``.
- ``Cache-Control: no-store`` on everything but ``/static/`` (token pages,
  dashboard data and exports must not stay in a shared browser cache).
"""

from __future__ import annotations

import hashlib
import hmac
import re
from collections.abc import Iterable

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from server.viz import origin_matches_host
from server.viz.relay import VISER_PAGE_CSP

CSP_DEFAULT = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:;"
    " font-src 'self'; connect-src 'self'; frame-src 'self'; worker-src 'self';"
    " frame-ancestors 'none'; base-uri 'none'; form-action 'self'; object-src 'none'"
)
# viser's page: one policy, defined where the relay sends it (its own headers win
# over this middleware's, so they must be the same policy).
CSP_VISER = VISER_PAGE_CSP
# A session report is a generated HTML file: figures and styles, never scripts.
CSP_REPORT = (
    "default-src 'none'; img-src 'self' data:; style-src 'self' 'unsafe-inline';"
    " font-src 'self' data:; frame-ancestors 'none'; base-uri 'none'; form-action 'none'"
)

_VISER_PATH = re.compile(r"^/observe/[^/]+/3d(/|$)")


def origin_allowed(origin: str | None, host: str | None, extra: Iterable[str] = ()) -> bool:
    """True if ``origin`` is the server's own (same host and port as the ``Host`` header,
    the check the viser relay applies too) or one of ``extra`` (exact
    ``scheme://host:port`` strings). Missing/'null' -> False."""
    if not origin or origin == "null":
        return False
    if origin.rstrip("/") in {e.rstrip("/") for e in extra}:
        return True
    return origin_matches_host(origin, host)


def sign(secret: bytes, purpose: str, value: str) -> str:
    """HMAC-SHA256 of ``purpose:value`` (hex): CSRF tokens of forms without a login."""
    return hmac.new(secret, f"{purpose}:{value}".encode(), hashlib.sha256).hexdigest()


def check_signature(secret: bytes, purpose: str, value: str, signature: object) -> bool:
    if not isinstance(signature, str) or len(signature) != 64:
        return False
    return tokens_equal(sign(secret, purpose, value), signature)


def tokens_equal(a: object, b: object) -> bool:
    """Constant-time comparison of two token strings (False unless both are str).

    Compared as UTF-8 bytes: ``compare_digest`` raises TypeError for a str with
    non-ASCII characters, which a forged field or header can hold (was a 500)."""
    if not isinstance(a, str) or not isinstance(b, str):
        return False
    return hmac.compare_digest(
        a.encode("utf-8", "surrogatepass"), b.encode("utf-8", "surrogatepass")
    )


def _headers_for(path: str) -> list[tuple[bytes, bytes]]:
    viser = _VISER_PATH.match(path) is not None
    out = [
        (b"content-security-policy", (CSP_VISER if viser else CSP_DEFAULT).encode()),
        (b"x-frame-options", b"SAMEORIGIN" if viser else b"DENY"),
        (b"x-content-type-options", b"nosniff"),
        (b"referrer-policy", b"no-referrer"),
        (b"cross-origin-opener-policy", b"same-origin"),
        (b"permissions-policy", b"camera=(), microphone=(), geolocation=(), usb=(), serial=()"),
    ]
    if not path.startswith("/static/"):
        out.append((b"cache-control", b"no-store"))
        out.append((b"pragma", b"no-cache"))
    return out


class SecurityHeadersMiddleware:
    """Pure ASGI middleware adding the headers above; a route's own headers win."""

    def __init__(self, app: ASGIApp, *, hsts: bool = False) -> None:
        self.app = app
        self.hsts = hsts

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        extra = _headers_for(scope.get("path", ""))
        if self.hsts:
            extra.append((b"strict-transport-security", b"max-age=31536000"))

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = list(message.get("headers", []))
                present = {k.lower() for k, _ in headers}
                headers.extend((k, v) for k, v in extra if k not in present)
                message = {**message, "headers": headers}
            await send(message)

        await self.app(scope, receive, send_with_headers)


class BodyLimitMiddleware:
    """Refuse request bodies over ``max_bytes`` with 413, declared or streamed.

    The body of a request with a body is read (at most ``max_bytes``) before the
    app sees it, so an oversized upload never reaches a handler. Websocket frames
    are limited separately (uvicorn's ``ws_max_size``, the endpoints' own check).
    """

    def __init__(self, app: ASGIApp, *, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = int(max_bytes)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope.get("method") in ("GET", "HEAD", "OPTIONS"):
            await self.app(scope, receive, send)
            return
        for key, value in scope.get("headers", []):
            if key == b"content-length" and (not value.isdigit() or int(value) > self.max_bytes):
                await _too_large(send)
                return
        chunks: list[bytes] = []
        size = 0
        while True:
            message = await receive()
            if message["type"] != "http.request":
                return  # the client went away
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.max_bytes:
                await _too_large(send)
                return
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": b"".join(chunks), "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


async def _too_large(send: Send) -> None:
    body = b'{"detail":"request body too large"}'
    await send(
        {
            "type": "http.response.start",
            "status": 413,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode()),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})
