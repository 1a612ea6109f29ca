"""First run: the one-time admin password must be changed at the first login (issue 14,
defect 10): every clinician page and API other than /password refuses until then."""

from __future__ import annotations

import pytest
from starlette.websockets import WebSocketDisconnect

from server.api._authdb import AuthDb
from server.cli.serve import first_run

from .conftest import ORIGIN, Env, build_env, form_csrf

NEW = "a brand new passphrase"


@pytest.fixture
def fresh(tmp_path):
    from fastapi.testclient import TestClient

    app, svc, holder, wall, mono = build_env(tmp_path)
    svc.accounts.remove("admin")
    password = first_run(svc)
    assert password is not None
    with TestClient(app) as client:
        yield Env(app, svc, client, holder["engine"], wall, mono), password


def _login(env: Env, password: str) -> None:
    page = env.client.get("/login")
    resp = env.client.post(
        "/login",
        data={"username": "admin", "password": password, "csrf_token": form_csrf(page.text)},
        follow_redirects=False,
    )
    assert resp.status_code == 303


def test_the_one_time_password_must_be_changed_first(fresh) -> None:
    env, password = fresh
    _login(env, password)
    page = env.client.get("/dashboard", follow_redirects=False)
    assert page.status_code == 303 and page.headers["location"] == "/password"
    assert env.client.get("/api/sessions").status_code == 403
    with (
        pytest.raises(WebSocketDisconnect),
        env.client.websocket_connect("/ws/clinician", headers=ORIGIN) as ws,
    ):
        ws.receive_json()
    form = env.client.get("/password")
    assert form.status_code == 200 and "one-time" in form.text
    csrf = form_csrf(form.text)
    bad = env.client.post(
        "/password", data={"current": password, "new": NEW, "repeat": NEW + "x", "csrf_token": csrf}
    )
    assert bad.status_code == 422 and "differ" in bad.text
    short = env.client.post(
        "/password",
        data={"current": password, "new": "short", "repeat": "short", "csrf_token": csrf},
    )
    assert short.status_code == 422 and "at least 10 characters" in short.text
    ok = env.client.post(
        "/password",
        data={"current": password, "new": NEW, "repeat": NEW, "csrf_token": csrf},
        follow_redirects=False,
    )
    assert ok.status_code == 303 and ok.headers["location"] == "/dashboard"
    assert env.client.get("/dashboard", follow_redirects=False).status_code == 200
    assert env.client.get("/api/sessions").status_code == 200
    assert env.svc.accounts.verify("admin", NEW)
    assert not env.svc.accounts.must_change("admin")


def test_an_existing_auth_database_gains_the_flag(tmp_path) -> None:
    import sqlite3

    path = tmp_path / "auth.sqlite"
    with sqlite3.connect(path) as c:  # the users table as it was before the flag
        c.execute(
            "CREATE TABLE users (name TEXT PRIMARY KEY, password_hash TEXT NOT NULL,"
            " created_utc TEXT NOT NULL, updated_utc TEXT NOT NULL)"
        )
        c.execute("INSERT INTO users VALUES ('alice', 'x', 'then', 'then')")
    db = AuthDb(path)
    with db.connect() as c:
        row = c.execute("SELECT must_change_password FROM users WHERE name='alice'").fetchone()
    assert row == (0,)  # existing accounts keep working
