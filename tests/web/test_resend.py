"""The dashboard's command survives its socket closing before the answer (chromium).

What CI saw: the three-role session test clicked "Start calibration" and cut every
socket right after; the command was lost with the closing connection and the
calibration never started. Here the engine double holds ``create_session`` (a gate in
the server's thread pool) while the server cuts the clinician's socket: the page must
send the command again on its next socket, the server must run it once and answer the
copy, and the page must show that answer (not "connection closed").
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from server.api import create_app
from tests.api._support import PASSWORD, GatedEngine, make_settings, serve, wait_until
from tests.web.test_session import WIDE, _context, _login

pytestmark = [pytest.mark.browser, pytest.mark.timeout(300)]


@pytest.fixture
def gated(tmp_path) -> Iterator[tuple[str, Any, GatedEngine]]:
    holder: dict[str, GatedEngine] = {}

    def factory(settings, root, hub, scene) -> GatedEngine:
        holder["engine"] = GatedEngine(root, "create_session")
        return holder["engine"]

    app = create_app(make_settings(tmp_path, allowed_hosts=("127.0.0.1",)), engine_factory=factory)
    svc = app.state.services
    svc.accounts.add("admin", PASSWORD)
    with serve(app) as port:
        try:
            yield f"http://127.0.0.1:{port}", svc, holder["engine"]
        finally:
            holder["engine"].gate.set()  # a failed test must not leave a thread waiting


def test_a_command_cut_off_by_a_socket_drop_is_sent_again_and_runs_once(chromium, gated) -> None:
    base, svc, engine = gated
    dash = _login(_context(chromium, WIDE), base)
    dash.fill("#new-code", "P33")
    dash.click("#create-session", no_wait_after=True)
    assert engine.entered.wait(60.0), "the command did not reach the engine"
    svc.hub.close_where(lambda c: c.role == "clinician", 1012)  # the answer's socket
    # The page's copy arrives on its next socket and waits for the running command.
    assert wait_until(lambda: svc.replies.replayed >= 1, timeout_s=60.0), "no copy was sent"
    engine.gate.set()
    dash.wait_for_selector("#cmd-msg:has-text('create_session done')", timeout=60_000)
    assert sum(c.type == "create_session" for c, _ in engine.handled) == 1
