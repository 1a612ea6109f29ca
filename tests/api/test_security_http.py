"""Security headers, host checking and token-page caching over HTTP."""

from __future__ import annotations

from .conftest import Env


def test_security_headers_on_pages(env: Env) -> None:
    h = env.client.get("/login").headers
    csp = h["content-security-policy"]
    assert "script-src 'self'" in csp and "frame-ancestors 'none'" in csp
    assert "unsafe-inline" not in csp.split("style-src")[0]
    assert h["x-frame-options"] == "DENY"
    assert h["x-content-type-options"] == "nosniff"
    assert h["referrer-policy"] == "no-referrer"
    assert h["cache-control"] == "no-store"


def test_token_pages_are_not_cached(env: Env) -> None:
    link = env.participant_link(confirmed=False)
    resp = env.client.get(f"/p/{link.token}")
    assert resp.status_code == 200 and resp.headers["cache-control"] == "no-store"
    obs = env.observer_link()
    assert env.client.get(f"/observe/{obs.token}").headers["cache-control"] == "no-store"


def test_static_files_are_cacheable_but_still_protected(env: Env) -> None:
    h = env.client.get("/static/css/app.css").headers
    assert "no-store" not in h.get("cache-control", "")
    assert h["x-content-type-options"] == "nosniff"


def test_viser_page_may_be_framed_by_our_own_pages_only(env: Env) -> None:
    obs = env.observer_link()
    resp = env.client.get(f"/observe/{obs.token}/3d/")
    assert resp.status_code == 503  # viser is disabled in these tests
    assert resp.headers["x-frame-options"] == "SAMEORIGIN"
    assert "frame-ancestors 'self'" in resp.headers["content-security-policy"]


def test_unknown_host_header_is_refused(env: Env) -> None:
    # DNS rebinding: a page on evil.example resolving to 127.0.0.1 sends Host: evil.example.
    resp = env.client.get("/login", headers={"host": "evil.example:8000"})
    assert resp.status_code == 400


def test_no_swagger_ui_from_a_cdn_but_a_schema(env: Env) -> None:
    assert env.client.get("/docs").status_code == 404
    schema = env.client.get("/openapi.json").json()
    assert "/api/commands" in schema["paths"]


def test_state_with_non_finite_numbers_is_still_json(env: Env) -> None:
    env.login()
    frame = {"t_s": 1.0, "seq": 1, "session_id": "S1", "phase": "block"}
    env.engine.open("S1", state=frame | {"q_f_deg": float("nan"), "k_nm_rad": float("inf")})
    resp = env.client.get("/api/state")
    assert resp.status_code == 200
    state = resp.json()["state"]
    assert (state["q_f_deg"], state["k_nm_rad"], state["t_s"]) == (None, None, 1.0)
