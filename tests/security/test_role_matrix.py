"""The role x route x credential matrix, generated from the app itself (issue 13).

Routes are read from the app's route table (every HTTP route, checked against the
OpenAPI schema, and every websocket route), never listed here. Each route must match
one rule of ``RULES`` (first match wins), which says who may pass; a route added
without a rule fails ``test_every_route_has_a_rule``. Every route is then called with
each credential:

- ``none``: nothing (a made-up link token where the path needs one);
- ``participant`` / ``observer``: a valid link of S1, used as the path token and also
  offered as cookie, bearer token and CSRF header (a link is no credential elsewhere);
- ``clinician``: a logged-in clinician with the CSRF header (and a made-up link token);
- ``wrong_scope``: a credential out of its scope: a withdrawn link of the route's own
  role, or for clinician routes a logged-out session's cookie.

Allowed means the request got past the credential check (any answer but the refusals
of that rule); refused means exactly the rule's refusal codes. Websockets: accepted
(snapshot first) or closed before accept.
"""

from __future__ import annotations

import re
import secrets
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from starlette.websockets import WebSocketDisconnect

from tests.api.conftest import ORIGIN, Env

CREDENTIALS = ("none", "participant", "observer", "clinician", "wrong_scope")


@dataclass(frozen=True)
class Rule:
    """Who passes (``allowed``) and what everyone else gets (``refused`` status codes;
    for websockets: closed before accept)."""

    name: str
    allowed: frozenset[str]
    refused: frozenset[int] = frozenset()
    # A refusal that is a redirect goes to the login form with ``next=`` (a successful
    # logout also redirects there, without ``next``).
    login_redirect: bool = False
    # Answers of an admitted request that are not errors of the route (viser is off).
    unavailable: frozenset[int] = frozenset()

    def refuses(self, code: int, location: str) -> bool:
        if code == 303 and self.login_redirect:
            return location.startswith("/login?next=")
        return code in self.refused


PUBLIC = Rule("public", frozenset(CREDENTIALS))
CLINICIAN_API = Rule("clinician api", frozenset({"clinician"}), frozenset({401}))
CLINICIAN_PAGE = Rule("clinician page", frozenset({"clinician"}), login_redirect=True)
CLINICIAN_FORM = Rule(
    "clinician form", frozenset({"clinician"}), frozenset({403}), login_redirect=True
)
PARTICIPANT = Rule("participant link", frozenset({"participant"}), frozenset({404, 410}))
OBSERVER = Rule("observer link", frozenset({"observer"}), frozenset({404, 410}))
OBSERVER_3D = Rule(
    "observer 3D relay",
    frozenset({"observer"}),
    frozenset({403, 404, 410}),
    unavailable=frozenset({503}),
)
WS_CLINICIAN = Rule("clinician websocket", frozenset({"clinician"}))
WS_PARTICIPANT = Rule("participant websocket", frozenset({"participant"}))
WS_OBSERVER = Rule("observer websocket", frozenset({"observer"}))

# (method, or "WS" for websockets; path pattern; rule). First match wins.
RULES: tuple[tuple[str, str, Rule], ...] = (
    ("GET", r"^/openapi\.json$", PUBLIC),
    ("GET", r"^/api/health$", PUBLIC),
    ("GET", r"^/login$", PUBLIC),
    ("POST", r"^/login$", PUBLIC),  # the form's own nonce and the rate limit guard it
    ("GET", r"^/$", PUBLIC),  # a redirect to the dashboard or the login
    ("POST", r"^/logout$", CLINICIAN_FORM),
    ("GET", r"^/password$", CLINICIAN_PAGE),
    ("POST", r"^/password$", CLINICIAN_FORM),
    ("GET", r"^/dashboard$", CLINICIAN_PAGE),
    ("GET", r"^/sessions/\{session_id\}/", CLINICIAN_PAGE),
    ("*", r"^/api/", CLINICIAN_API),
    ("*", r"^/p/\{token\}(/|$)", PARTICIPANT),
    ("GET", r"^/observe/\{token\}/3d", OBSERVER_3D),
    ("GET", r"^/observe/\{token\}$", OBSERVER),
    ("WS", r"^/ws/clinician$", WS_CLINICIAN),
    ("WS", r"^/ws/participant/\{token\}$", WS_PARTICIPANT),
    ("WS", r"^/ws/observer/\{token\}$", WS_OBSERVER),
    ("WS", r"^/observe/\{token\}/3d/?$", WS_OBSERVER),
)


def _walk(routes: Any, prefix: str = "") -> Iterator[tuple[str, str]]:
    """(method or "WS", path) of every route, through included routers."""
    for r in routes:
        original = getattr(r, "original_router", None)
        if original is not None:  # an included router (FastAPI >= 0.16x keeps them nested)
            ctx = getattr(r, "include_context", None)
            yield from _walk(original.routes, prefix + (getattr(ctx, "prefix", "") or ""))
            continue
        path = prefix + getattr(r, "path", "")
        methods = getattr(r, "methods", None)
        if type(r).__name__ == "Mount":
            continue  # /static: files, no credential (checked in tests/api)
        if methods:
            for m in sorted(set(methods) - {"HEAD"}):
                yield m, path
        else:
            yield "WS", path


def routes_of(app: Any) -> list[tuple[str, str]]:
    """Every route, the logout last (it ends the session the others are called with)."""
    return sorted(set(_walk(app.routes)), key=lambda r: (r == ("POST", "/logout"), r))


def rule_for(method: str, path: str) -> Rule | None:
    for m, pattern, rule in RULES:
        if (m == method or (m == "*" and method != "WS")) and re.search(pattern, path):
            return rule
    return None


def test_every_route_has_a_rule(make_env: Any) -> None:
    env: Env = make_env()
    routes = routes_of(env.app)
    schema = env.app.openapi()["paths"]
    # The OpenAPI schema and the route table agree: every documented operation is routed.
    documented = {(m.upper(), p) for p, ops in schema.items() for m in ops}
    assert documented <= set(routes), documented - set(routes)
    assert any(m == "WS" for m, _ in routes)
    missing = [(m, p) for m, p in routes if rule_for(m, p) is None]
    assert not missing, f"routes without a rule in RULES: {missing}"


def test_a_route_without_a_rule_is_caught(make_env: Any) -> None:
    """The check above does fail: a route added to the app matches no rule."""
    env: Env = make_env()
    env.app.add_api_route("/debug/dump", lambda: {"x": 1}, methods=["GET"])
    env.app.add_api_websocket_route("/ws/debug", lambda ws: None)
    missing = [(m, p) for m, p in routes_of(env.app) if rule_for(m, p) is None]
    assert ("GET", "/debug/dump") in missing and ("WS", "/ws/debug") in missing


@dataclass
class Creds:
    tokens: dict[str, str]  # credential -> path token
    headers: dict[str, dict[str, str]]
    cookies: dict[str, dict[str, str]]
    link_csrf: dict[str, str]


def _creds(env: Env) -> Creds:
    csrf = env.login()
    clinician_cookie = env.client.cookies.get("il_session") or ""
    env.engine.open("S1")
    p = env.participant_link("S1")
    o = env.observer_link("S1")
    gone_p = env.participant_link("S1")
    env.svc.links.revoke(gone_p.id)
    gone_o = env.observer_link("S1")
    env.svc.links.revoke(gone_o.id)
    nobody = secrets.token_urlsafe(32)
    # A logged-out clinician's cookie (session ended server-side).
    from fastapi.testclient import TestClient

    from tests.api._support import login

    other = TestClient(env.app)
    other_csrf = login(other)
    old_cookie = other.cookies.get("il_session") or ""
    other.post("/logout", data={"csrf_token": other_csrf})
    env.client.cookies.clear()

    def as_link(tok: str) -> dict[str, str]:
        return {"Authorization": f"Bearer {tok}", "X-CSRF-Token": tok}

    return Creds(
        tokens={
            "none": nobody,
            "participant": p.token,
            "observer": o.token,
            "clinician": nobody,
            "wrong_scope:participant": gone_p.token,
            "wrong_scope:observer": gone_o.token,
            "wrong_scope": nobody,
        },
        headers={
            "none": {},
            "participant": as_link(p.token),
            "observer": as_link(o.token),
            "clinician": {"X-CSRF-Token": csrf},
            "wrong_scope": {"X-CSRF-Token": other_csrf},
        },
        cookies={
            "none": {},
            "participant": {"il_session": p.token},
            "observer": {"il_session": o.token},
            "clinician": {"il_session": clinician_cookie},
            "wrong_scope": {"il_session": old_cookie},
        },
        link_csrf={k: env.link_csrf(v) for k, v in (("p", p.token), ("gp", gone_p.token))},
    )


def _fill(path: str, token: str) -> str:
    return (
        path.replace("{token}", token)
        .replace("{session_id}", "S1")
        .replace("{questionnaire_id}", "paper")
        .replace("{link_id}", "1")
        .replace("{name}", "report.css")
        .replace("{asset_path:path}", "index.html")
    )


def _token_for(creds: Creds, cred: str, rule: Rule) -> str:
    if cred == "wrong_scope" and rule in (PARTICIPANT, WS_PARTICIPANT):
        return creds.tokens["wrong_scope:participant"]
    if cred == "wrong_scope" and rule in (OBSERVER, OBSERVER_3D, WS_OBSERVER):
        return creds.tokens["wrong_scope:observer"]
    return creds.tokens[cred]


def _http(env: Env, creds: Creds, method: str, path: str, cred: str, rule: Rule) -> tuple[int, str]:
    token = _token_for(creds, cred, rule)
    url = _fill(path, token)
    if "/questionnaire/" in url:
        url += "?block_index=0&occasion=0"
    env.client.cookies.clear()
    for k, v in creds.cookies[cred].items():
        env.client.cookies.set(k, v)
    kwargs: dict[str, Any] = {"headers": creds.headers[cred], "follow_redirects": False}
    if method == "POST":
        if path.startswith("/api/"):
            kwargs["json"] = {}
        else:  # forms: the CSRF field each form expects (a valid one where we have it)
            field = creds.headers[cred].get("X-CSRF-Token", "")
            if rule is PARTICIPANT:
                field = env.link_csrf(token)
            kwargs["data"] = {"csrf_token": field}
    r = env.client.request(method, url, **kwargs)
    env.client.cookies.clear()
    return r.status_code, r.headers.get("location", "")


def _ws_accepted(env: Env, creds: Creds, path: str, cred: str, rule: Rule) -> bool:
    url = _fill(path, _token_for(creds, cred, rule))
    env.client.cookies.clear()
    headers = {**ORIGIN, **creds.headers[cred]}
    for k, v in creds.cookies[cred].items():
        env.client.cookies.set(k, v)
    try:
        with env.client.websocket_connect(url, headers=headers) as ws:
            ws.receive_text()  # the snapshot (or the relay's first frame)
            return True
    except WebSocketDisconnect:
        return False
    finally:
        env.client.cookies.clear()


def test_every_route_refuses_or_admits_each_credential_as_its_rule_says(make_env: Any) -> None:
    env: Env = make_env()
    creds = _creds(env)
    problems = []
    # The clinician last: its pass over the routes ends with the logout.
    for cred in sorted(CREDENTIALS, key=lambda c: c == "clinician"):
        problems += [(cred, *p) for p in _problems(env, creds, cred)]
    assert not problems, problems


def _problems(env: Env, creds: Creds, cred: str) -> list[tuple[Any, ...]]:
    problems: list[tuple[Any, ...]] = []
    for method, path in routes_of(env.app):
        rule = rule_for(method, path)
        assert rule is not None, (method, path)
        allowed = cred in rule.allowed
        if method == "WS":
            if rule.name == "observer websocket" and "/3d" in path:
                continue  # the relay's backend (viser) is off in tests: see test_connections
            got = _ws_accepted(env, creds, path, cred, rule)
            if got != allowed:
                problems.append((method, path, "accepted" if got else "refused"))
            continue
        code, location = _http(env, creds, method, path, cred, rule)
        if code >= 500 and not (allowed and code in rule.unavailable):
            problems.append((method, path, code))
        elif allowed and rule.refuses(code, location):
            problems.append((method, path, code, location, "should pass"))
        elif not allowed and not rule.refuses(code, location):
            problems.append((method, path, code, location, f"should be refused ({rule.name})"))
    return problems
