"""The 3D view's pages carry the documented viser policy (issue 13, item 9).

docs/api.md ("Headers") and server/api/_security.py document the policy of viser's
page: only our own origin for scripts, styles, connections and workers (plus the
inline styles, blob workers and WebAssembly viser's bundle needs), framing only by
our own observer page. The relay used to send its own header with only
``frame-ancestors 'self'``, which replaced that policy.
"""

from __future__ import annotations

import base64
import hashlib
import re
from collections.abc import Iterator
from typing import Any

import httpx
import pytest

from server.dynamics import puma560
from server.viz.scene import ObserverScene

# The documented policy, copied here on purpose: a change must be a visible decision.
DOCUMENTED = {
    "default-src": "'self'",
    "script-src": "'self' 'wasm-unsafe-eval' blob:",
    "style-src": "'self' 'unsafe-inline'",
    "img-src": "'self' data: blob:",
    "font-src": "'self' data:",
    "connect-src": "'self' data: blob:",
    "worker-src": "'self' blob:",
    "frame-ancestors": "'self'",
    "base-uri": "'self'",
    "form-action": "'none'",
    "object-src": "'none'",
}


def _directives(header: str) -> dict[str, str]:
    out = {}
    for part in header.split(";"):
        name, _, value = part.strip().partition(" ")
        if name:
            out[name] = value.strip()
    return out


@pytest.fixture(scope="module")
def scene() -> Iterator[ObserverScene]:
    with ObserverScene(puma560(), autostart=False) as s:
        yield s


@pytest.mark.parametrize("path", ["3d/", "3d/index.html"])
def test_viser_pages_carry_the_documented_csp(make_live: Any, scene: Any, path: str) -> None:
    live = make_live(scene=scene)
    token = live.svc.links.create("observer", None).token
    r = httpx.get(f"{live.base}/observe/{token}/{path}", timeout=30.0)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    got = _directives(r.headers["content-security-policy"])
    # viser's page boots from an inline script: exactly the hashes of the page's own
    # inline scripts are added to script-src (computed here from the body), nothing else.
    bodies = re.findall(
        rb"<script(?![^>]*\bsrc=)[^>]*>(.*?)</script>", r.content, re.DOTALL | re.IGNORECASE
    )
    assert bodies, "viser's page has no inline script: the hash rule is untested"
    hashes = [
        "'sha256-" + base64.b64encode(hashlib.sha256(b).digest()).decode() + "'" for b in bodies
    ]
    script_src = got.pop("script-src").split()
    n = len(hashes)
    assert script_src[0] == "'self'" and sorted(script_src[1 : 1 + n]) == sorted(hashes)
    # The boot script's children may run ('strict-dynamic') and the bundle evaluates
    # strings ('unsafe-eval'): without them the view never connects in chromium.
    assert script_src[1 + n :] == [
        "'strict-dynamic'",
        "'unsafe-eval'",
        *DOCUMENTED["script-src"].split()[1:],
    ]
    assert got == {k: v for k, v in DOCUMENTED.items() if k != "script-src"}
    assert r.headers["x-frame-options"] == "SAMEORIGIN"
    assert r.headers["referrer-policy"] == "no-referrer"
    assert r.headers["cache-control"] == "no-store"
