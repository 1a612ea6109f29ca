"""Helpers of the security suite: a live server on loopback, logins, an instrumented hasher.

Every test here talks to a real uvicorn on 127.0.0.1 (ephemeral port) or to the app
through Starlette's TestClient; nothing leaves the machine. Waits are bounded waits on
conditions (``wait_until``), never sleeps, and assertions are on counts and status codes.
"""

from __future__ import annotations

import re
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import httpx
import pytest
from argon2 import PasswordHasher

from server.api import create_app
from server.api._services import Services
from tests.api._support import (
    PASSWORD,
    FakeEngine,
    fake_engine_factory,
    make_session,
    make_settings,
    serve,
    wait_until,
)

__all__ = ["PASSWORD", "GatedHasher", "Live", "login_form", "wait_until"]


class GatedHasher(PasswordHasher):
    """A cheap argon2id hasher whose ``verify`` waits for ``gate`` and counts itself.

    ``in_flight`` / ``max_in_flight``: verifications running now / at most at once;
    ``threads``: names of the threads that ran them. The gate starts open.
    """

    def __init__(self) -> None:
        super().__init__(time_cost=1, memory_cost=8192, parallelism=1)
        self.gate = threading.Event()
        self.gate.set()
        self._lock = threading.Lock()
        self.in_flight = 0
        self.max_in_flight = 0
        self.calls = 0
        self.threads: list[str] = []

    def verify(self, hash: str | bytes, password: str | bytes) -> bool:
        with self._lock:
            self.calls += 1
            self.in_flight += 1
            self.max_in_flight = max(self.max_in_flight, self.in_flight)
            self.threads.append(threading.current_thread().name)
        try:
            self.gate.wait(30.0)  # bounded: a broken test fails instead of hanging
            return super().verify(hash, password)
        finally:
            with self._lock:
                self.in_flight -= 1

    def reset_counts(self) -> None:
        with self._lock:
            self.max_in_flight = self.in_flight
            self.calls = 0
            self.threads.clear()


@dataclass
class Live:
    """A running server: its services, engine double, port and instrumented hasher."""

    svc: Services
    engine: FakeEngine
    port: int
    hasher: GatedHasher

    @property
    def base(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    @property
    def origin(self) -> str:
        return self.base

    @property
    def ws_base(self) -> str:
        return f"ws://127.0.0.1:{self.port}"

    def client(self) -> httpx.Client:
        return httpx.Client(base_url=self.base, timeout=30.0)

    def login(self, client: httpx.Client, user: str = "admin") -> str:
        """Log ``client`` in as ``user``; returns the CSRF token of the session."""
        nonce_csrf = login_form(client)
        r = client.post(
            "/login",
            data={"username": user, "password": PASSWORD, "csrf_token": nonce_csrf},
            follow_redirects=False,
        )
        assert r.status_code == 303, r.text
        return str(client.get("/api/me").json()["csrf_token"])


def login_form(client: httpx.Client) -> str:
    """GET the login form (sets the nonce cookie); returns its CSRF field."""
    page = client.get("/login")
    m = re.search(r'name="csrf_token" value="([^"]+)"', page.text)
    assert m is not None, "the login form has a CSRF field"
    return m.group(1)


def start_live(tmp_path: Any, scene: Any = None, **overrides: Any) -> Iterator[Live]:
    holder: dict[str, Any] = {}
    settings = make_settings(tmp_path, allowed_hosts=("127.0.0.1",), **overrides)
    app = create_app(settings, engine_factory=fake_engine_factory(holder), scene=scene)
    svc = app.state.services
    hasher = GatedHasher()
    svc.accounts.hasher = hasher
    svc.accounts.add("admin", PASSWORD)
    make_session(svc.data_root, "S1")
    make_session(svc.data_root, "S2", code="P02")
    with serve(app) as port:
        yield Live(svc, holder["engine"], port, hasher)


@pytest.fixture
def live(tmp_path: Any) -> Iterator[Live]:
    yield from start_live(tmp_path)


@pytest.fixture
def make_live(tmp_path: Any) -> Iterator[Any]:
    """Factory: ``make_live(scene=..., **settings)`` -> a running :class:`Live`."""
    gens: list[Iterator[Live]] = []

    def factory(scene: Any = None, **overrides: Any) -> Live:
        gen = start_live(tmp_path, scene=scene, **overrides)
        gens.append(gen)
        return next(gen)

    yield factory
    for gen in gens:
        for _ in gen:  # runs the generator's cleanup (stops uvicorn)
            pass


# The API suite's TestClient environment (FakeEngine, injected clocks), reused here.
from tests.api.conftest import make_env  # noqa: E402, F401
