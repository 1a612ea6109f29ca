"""The engine `serve` builds: its own process by default, inline as a setting; the
dashboard's engine health and its "Restart engine" (route, topic, page; no browser)."""

from __future__ import annotations

import re
import threading
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from pydantic import ValidationError

from server.api import Hub, Settings, cpu_plan, create_app
from server.api._views import full_view, participant_view
from server.api._wiring import default_engine
from server.cli import build_parser
from server.cli.serve import settings_from_args
from server.runtime import CommandResult, Engine, EngineProcess, FakeClock
from server.runtime._health import HealthWindow
from server.runtime._loop import LoopRunner
from server.runtime.payloads import Snapshot
from server.storage import DataRoot

from ._support import PASSWORD, PROTOCOLS, login, make_settings

WEB = Path(__file__).resolve().parents[2] / "web"


def test_the_default_engine_runs_in_its_own_process(tmp_path: Path) -> None:
    s = Settings(data_dir=tmp_path / "data", protocols_dir=PROTOCOLS)  # serve's defaults
    assert (s.engine_mode, s.realtime_priority, s.pin_cpus) == ("process", 10, True)
    engine = default_engine(s, DataRoot(tmp_path / "data"), Hub(), None)  # not started
    assert isinstance(engine, EngineProcess)
    assert engine.factory == "server.api._wiring:process_engine"
    assert engine.config.realtime_priority == 10  # the measured configuration
    plan = cpu_plan()
    assert engine.cpus == (None if plan is None else tuple(plan[0]))


def test_inline_engine_is_a_setting(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("IMPEDANCE_LAB_ENGINE_MODE", "inline")
    s = make_settings(tmp_path)
    assert s.engine_mode == "inline"
    engine = default_engine(s, DataRoot(tmp_path / "data"), Hub(), None)
    assert isinstance(engine, Engine)
    with pytest.raises(ValidationError, match="engine_mode"):
        Settings(engine_mode="thread")
    with pytest.raises(ValidationError, match="realtime_priority"):
        Settings(realtime_priority=120)


def test_serve_flags_choose_the_engine() -> None:
    args = build_parser().parse_args(["serve", "--engine", "inline", "--realtime-priority", "0"])
    s = settings_from_args(args)
    assert (s.engine_mode, s.realtime_priority) == ("inline", None)
    s = settings_from_args(build_parser().parse_args(["serve", "--no-pin"]))
    assert (s.engine_mode, s.pin_cpus, s.realtime_priority) == ("process", False, 10)
    with pytest.raises(SystemExit):
        build_parser().parse_args(["serve", "--engine", "thread"])


def test_cpu_plan_keeps_the_last_cpu_for_the_engine() -> None:
    assert cpu_plan([0, 1]) == ([1], [0])
    assert cpu_plan([3, 0, 2]) == ([3], [0, 2])
    assert cpu_plan([0]) is None


class _Restartable(EngineProcess):
    """An EngineProcess double that never spawns: the route's side only."""

    def __init__(self) -> None:  # no process, no pipes
        self.restarted = 0

    def start(self) -> None:
        return None

    def stop(self) -> None:
        return None

    def snapshot(self, session_id: str | None = None) -> Snapshot:
        return Snapshot(open=False, phase="idle")

    def restart(self) -> CommandResult:
        self.restarted += 1
        return CommandResult(ok=True, message="engine restarted; session S1 reopened")


def test_restart_route_restarts_the_engine_process(tmp_path: Path) -> None:
    engine = _Restartable()
    app = create_app(make_settings(tmp_path), engine=engine, hub=Hub())
    app.state.services.accounts.add("admin", PASSWORD)
    with TestClient(app) as client:
        csrf = login(client)
        headers = {"origin": "http://testserver"}
        assert client.post("/api/engine/restart", headers=headers).status_code == 403  # no CSRF
        assert engine.restarted == 0
        r = client.post("/api/engine/restart", headers={**headers, "X-CSRF-Token": csrf})
        assert r.status_code == 200 and r.json()["message"].endswith("reopened")
        assert engine.restarted == 1


def test_restart_route_refuses_an_inline_engine(env: Any) -> None:
    origin = {"origin": "http://testserver"}
    assert env.client.post("/api/engine/restart", headers=origin).status_code == 401
    tok = env.observer_link().token  # a link token is no clinician credential
    assert (
        env.client.post("/api/engine/restart", headers={**origin, "X-CSRF-Token": tok}).status_code
        == 401
    )
    csrf = env.login()
    r = env.client.post(
        "/api/engine/restart", headers={"origin": "http://testserver", "X-CSRF-Token": csrf}
    )
    assert r.status_code == 409 and "inline" in r.json()["message"]


def _health_payloads(tmp_path: Path) -> list[dict[str, Any]]:
    clock = FakeClock()
    loop = LoopRunner(250.0, lambda info: None, clock)
    loop.run(10)
    running = HealthWindow(loop).sample(clock.now())
    down = EngineProcess({}, tmp_path, Hub()).down_health()  # never started
    return [running.to_wire(), down.to_wire()]  # what the page receives


class _Catch:
    def __init__(self) -> None:
        self.health: list[Any] = []
        self.got = threading.Event()

    def publish(self, topic: str, payload: Any) -> None:
        if topic == "health":
            self.health.append(payload)
            self.got.set()


def test_health_topic_reaches_clinicians_not_participants(tmp_path: Path) -> None:
    catch = _Catch()
    engine = Engine({"protocols_dir": str(PROTOCOLS)}, tmp_path / "data", catch)
    engine.start()  # the real loop: its health reporter publishes once a second
    try:
        assert catch.got.wait(30.0)
    finally:
        engine.stop()
    published = catch.health[0]  # exactly what the engine hands to the publisher
    hub = Hub()
    hub.publish("health", published)
    assert hub.unknown_topics == 0 and hub.published == 1
    shown = full_view(None)("health", published)
    assert shown is not None and shown["level"] in ("ok", "warn") and shown["ticks"] > 0
    assert participant_view("S1")("health", published) is None


def test_dashboard_renders_engine_health(env: Any, tmp_path: Path) -> None:
    env.login()
    page = env.client.get("/dashboard").text
    # The pill sits next to the live indicator; the restart button starts hidden.
    top = page[page.index('id="conn"') : page.index('id="top-session"')]
    assert 'id="engine-health"' in top and 'id="restart-engine"' in top
    assert re.search(r'<button[^>]*id="restart-engine"[^>]*hidden', page)
    js = env.client.get("/static/js/dash_health.js")
    assert js.status_code == 200 and js.text.startswith("// @ts-check")
    # Every field the page reads is in both payloads the server sends.
    read = set(re.findall(r"\bh\.([a-z_0-9]+)", js.text))
    assert {"state", "level", "tick_p99_s", "missed_deadlines", "can_restart"} <= read
    for payload in _health_payloads(tmp_path):
        assert read <= set(payload), read - set(payload)
        assert payload["level"] in ("ok", "warn", "bad")
    assert "/api/engine/restart" in js.text
    dashboard = (WEB / "static/js/dashboard.js").read_text()
    assert 'from "./dash_health.js"' in dashboard
    assert 'topic === "health"' in dashboard and "renderHealth(d.health)" in dashboard
    ws = (WEB / "static/js/ws.js").read_text()
    topics = re.search(r"const TOPICS = \[([^\]]*)\]", ws)
    assert topics is not None and '"health"' in topics.group(1)
