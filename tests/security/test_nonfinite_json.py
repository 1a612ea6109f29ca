"""Non-finite numbers in JSON (issue 13 item 8): NaN, Infinity, -Infinity and numbers
that overflow to infinity (1e999) are refused with a 422 that names the field, on every
route of the OpenAPI schema that takes a JSON body and on every websocket, never a 500.
The routes are read from the app's own schema, so a new JSON route is covered too."""

from __future__ import annotations

import asyncio
import json
import math
from typing import Any

import pytest
from fastapi.exceptions import RequestValidationError
from starlette.requests import Request

from tests.api.conftest import ORIGIN, Env

NON_FINITE = ("NaN", "Infinity", "-Infinity", "1e999", "-1e999")


def _json_routes(app: Any) -> list[tuple[str, str, list[str]]]:
    """(method, path with S1 for ids, top-level field names) of every JSON-body route."""
    spec = app.openapi()
    out = []
    for path, ops in spec["paths"].items():
        for method, op in ops.items():
            body = (op.get("requestBody") or {}).get("content", {}).get("application/json")
            if body is None:
                continue
            fields = sorted(_properties(spec, body["schema"]))
            out.append((method.upper(), path.replace("{session_id}", "S1"), fields))
    return out


def _properties(spec: dict, schema: dict) -> set[str]:
    if "$ref" in schema:
        name = schema["$ref"].rsplit("/", 1)[-1]
        schema = spec["components"]["schemas"][name]
    props = set(schema.get("properties", {}))
    for alt in schema.get("oneOf", []) + schema.get("anyOf", []):
        props |= _properties(spec, alt)
    return props


def _strict(text: str) -> Any:
    """Parse as strict JSON: a NaN in a response would itself be a bug."""

    def bad(c: str) -> Any:
        raise AssertionError(f"response holds {c}")

    return json.loads(text, parse_constant=bad)


def test_every_json_route_refuses_non_finite_numbers_naming_the_field(make_env: Any) -> None:
    env: Env = make_env()
    csrf = env.login()
    headers = {"X-CSRF-Token": csrf, "content-type": "application/json"}
    routes = _json_routes(env.app)
    # The four routes of the probe, at least; the rest come from the schema.
    assert {p for _, p, _ in routes} >= {
        "/api/commands",
        "/api/links",
        "/api/participants",
        "/api/sessions/S1/exports",
    }
    for method, path, fields in routes:
        assert fields, path
        for i, literal in enumerate(NON_FINITE):
            field = fields[i % len(fields)]
            body = f'{{"{field}": {literal}, "type": "select_source"}}'
            if field == "type":
                body = f'{{"type": {literal}}}'
            r = env.client.request(method, path, content=body, headers=headers)
            assert r.status_code == 422, (path, body, r.status_code, r.text[:200])
            detail = _strict(r.text)["detail"]
            assert detail[0]["loc"] == ["body", field], (path, detail)
            assert "finite" in detail[0]["msg"]
    # Nested, inside a list: the location is the whole path.
    body = '{"type": "select_source", "kind": "synthetic", "settings": {"x": [0, Infinity]}}'
    r = env.client.post("/api/commands", content=body, headers=headers)
    assert r.status_code == 422, r.text
    assert _strict(r.text)["detail"][0]["loc"] == ["body", "settings", "x", 1]
    assert env.engine.handled == []  # nothing reached the engine


def test_a_validation_error_holding_nan_is_still_a_422(make_env: Any) -> None:
    """The handler's own output is strict JSON whatever the error holds (it was a 500)."""
    env: Env = make_env()
    handler = env.app.exception_handlers[RequestValidationError]
    err = RequestValidationError(
        [{"type": "float_type", "loc": ("body", "x"), "msg": "bad", "input": math.nan}]
    )
    scope = {"type": "http", "method": "POST", "path": "/", "headers": [], "query_string": b""}
    resp = asyncio.run(handler(Request(scope), err))
    assert resp.status_code == 422
    detail = _strict(resp.body.decode())["detail"]
    assert detail[0]["loc"] == ["body", "x"] and detail[0]["input"] is None


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "1e999"])
def test_websockets_refuse_non_finite_numbers(make_env: Any, literal: str) -> None:
    env: Env = make_env()
    link = env.participant_link()
    env.engine.open("S1")
    with env.client.websocket_connect(f"/ws/participant/{link.token}", headers=ORIGIN) as ws:
        assert ws.receive_json()["type"] == "snapshot"
        ws.send_text(f'{{"type": "virtual_emg", "wrist": {literal}, "cocontraction": 0, "seq": 1}}')
        err = _strict(ws.receive_text())
        assert err["type"] == "error" and err["code"] == "invalid"
        assert err["message"].startswith("wrist")
        inner = f'{{"type": "ready", "x": {{"y": {literal}}}}}'
        ws.send_text(f'{{"type": "command", "id": "c1", "command": {inner}}}')
        err = _strict(ws.receive_text())
        assert err["code"] == "invalid" and err["message"].startswith("command.x.y"), err
    assert env.engine.virtual == [] and env.engine.handled == []
