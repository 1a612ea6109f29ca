"""Fetches viser's client files from its loopback HTTP server for the relay.

Viser serves its client (one self-contained `index.html` in viser 1.x, plus any
file next to it in later builds) from the same port as its websocket. We fetch
it with httpx and hand it on with headers suited to a page whose URL carries a
secret token: no caching, no Referer, no framing by other sites.
"""

from __future__ import annotations

import base64
import hashlib
import re
from urllib.parse import quote

import httpx
from starlette.responses import Response

VISER_HOST = "127.0.0.1"

# viser's client is a prebuilt React/three.js bundle: inline styles, blob: workers and
# WebAssembly (zstd/msgpack decoders); still only our own origin. The observer page
# may frame the view (same origin); nobody else may.
VISER_PAGE_CSP = (
    "default-src 'self'; script-src 'self' 'wasm-unsafe-eval' blob:;"
    " style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; font-src 'self' data:;"
    " connect-src 'self' data: blob:; worker-src 'self' blob:; frame-ancestors 'self';"
    " base-uri 'self'; form-action 'none'; object-src 'none'"
)

PAGE_HEADERS = {
    "Cache-Control": "no-store",
    "Referrer-Policy": "no-referrer",  # the token is in the URL
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "SAMEORIGIN",
    "Content-Security-Policy": VISER_PAGE_CSP,
}


# An inline <script> without a src attribute; its text is what a CSP hash covers.
_INLINE_SCRIPT = re.compile(
    rb"<script(?![^>]*\bsrc=)[^>]*>(.*?)</script>", re.DOTALL | re.IGNORECASE
)


# Added to script-src beside the boot script's hash (see page_csp).
BOOT_SCRIPT_SOURCES = ("'strict-dynamic'", "'unsafe-eval'")


def inline_script_hashes(html: bytes) -> list[str]:
    """CSP source expressions (``'sha256-...'``) of the page's inline scripts.

    viser's index.html boots from one inline script (it unpacks the bundle), which
    ``script-src 'self'`` alone blocks; allowing exactly these hashes keeps every
    other inline script out."""
    return [
        "'sha256-" + base64.b64encode(hashlib.sha256(body).digest()).decode("ascii") + "'"
        for body in _INLINE_SCRIPT.findall(html)
    ]


def page_csp(html: bytes) -> str:
    """VISER_PAGE_CSP with the page's own inline scripts allowed by hash.

    The boot script unpacks viser's bundle into a script it creates and the bundle
    evaluates code from strings: ``'strict-dynamic'`` lets only scripts made by the
    hashed boot script run (parser-inserted inline scripts stay blocked) and
    ``'unsafe-eval'`` is what the bundle needs. Measured in chromium: without either,
    the 3D view never connects (tests/viz/test_browser.py)."""
    hashes = inline_script_hashes(html)
    if not hashes:
        return VISER_PAGE_CSP
    allowed = " ".join([*hashes, *BOOT_SCRIPT_SOURCES])
    return VISER_PAGE_CSP.replace("script-src 'self'", f"script-src 'self' {allowed}", 1)


def safe_asset_path(asset_path: str) -> bool:
    """False for paths that try to leave the client root ('..', '.', backslashes)."""
    if "\\" in asset_path or "\x00" in asset_path:
        return False
    return all(seg not in ("..", ".") for seg in asset_path.split("/"))


async def fetch_viser_file(port: int, asset_path: str, timeout_s: float = 5.0) -> Response:
    """GET `/<asset_path>` ('' = the page) from viser on 127.0.0.1:`port`.

    200 -> the body with viser's content type; 404 -> 404; anything else,
    or viser unreachable -> 502/503 with a short plain-text reason.
    """
    url = f"http://{VISER_HOST}:{port}/{quote(asset_path)}"
    try:
        async with httpx.AsyncClient(timeout=timeout_s) as client:
            upstream = await client.get(url, headers={"Accept-Encoding": "identity"})
    except httpx.HTTPError:
        return Response("3D view unavailable", status_code=503, media_type="text/plain")
    if upstream.status_code == 404:
        return Response("not found", status_code=404, media_type="text/plain")
    if upstream.status_code != 200:
        return Response("3D view error", status_code=502, media_type="text/plain")
    media_type = upstream.headers.get("content-type", "application/octet-stream")
    headers = dict(PAGE_HEADERS)
    if media_type.startswith("text/html"):
        headers["Content-Security-Policy"] = page_csp(upstream.content)
    return Response(upstream.content, media_type=media_type, headers=headers)
