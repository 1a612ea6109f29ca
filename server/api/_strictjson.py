"""Strict JSON in: no NaN/Infinity (browsers cannot send them, Python's ``json`` accepts them).

``loads_finite`` refuses ``NaN``, ``Infinity``, ``-Infinity`` and numbers that overflow
to infinity (``1e999``), which Python's ``json`` accepts but JSON does not;
``FiniteJsonMiddleware`` applies it to every JSON request body before any handler
(422 naming the field), and the websocket parser applies it to every frame. Strict
JSON out is the runtime's typed encoding (``server.runtime.payloads.encode_json``:
non-finite floats become null); ``json_response`` and ``validation_error_body`` use it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Awaitable, Callable, MutableMapping
from typing import Any

import msgspec
from starlette.responses import Response

from server.runtime.payloads import encode_json

Loc = tuple[str | int, ...]
NON_FINITE_MSG = "Input should be a finite number"


def json_response(obj: object, status_code: int = 200) -> Response:
    """A strict JSON response (non-finite floats null, numpy values numbers, payloads typed)."""
    return Response(encode_json(obj), status_code=status_code, media_type="application/json")


class NonFiniteNumberError(ValueError):
    """A JSON document holds a non-finite number; ``loc`` is its path (keys, indices)."""

    def __init__(self, loc: Loc, literal: str) -> None:
        where = ".".join(str(p) for p in loc) or "body"
        super().__init__(f"{where}: {NON_FINITE_MSG} (got {literal[:20]})")
        self.loc = loc
        self.literal = literal


class _NonFinite(str):
    """Placeholder for a non-finite literal while parsing (its text)."""


def _float(text: str) -> float | _NonFinite:
    value = float(text)
    return value if math.isfinite(value) else _NonFinite(text)


def _first_non_finite(value: Any, loc: Loc) -> NonFiniteNumberError | None:
    if isinstance(value, _NonFinite):
        return NonFiniteNumberError(loc, str(value))
    if isinstance(value, dict):
        items: Any = value.items()
    elif isinstance(value, list):
        items = enumerate(value)
    else:
        return None
    for key, item in items:
        found = _first_non_finite(item, (*loc, key))
        if found is not None:
            return found
    return None


def loads_finite(text: str | bytes) -> Any:
    """``json.loads`` that raises NonFiniteNumberError for NaN/Infinity/overflowing numbers
    (and ValueError for text that is not JSON, RecursionError for absurd nesting)."""
    data = json.loads(text, parse_constant=_NonFinite, parse_float=_float)
    found = _first_non_finite(data, ())
    if found is not None:
        raise found
    return data


Scope = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[MutableMapping[str, Any]]]
Send = Callable[[MutableMapping[str, Any]], Awaitable[None]]


class FiniteJsonMiddleware:
    """Pure ASGI middleware: a JSON request body with a non-finite number gets a 422 in
    FastAPI's validation-error shape (``loc`` ["body", ...path]) before any handler.

    Place it inside the body-size limit (the body is read whole). A body that is not
    JSON at all is passed on: the route's own validation answers it.
    """

    def __init__(self, app: Callable[[Scope, Receive, Send], Awaitable[None]]) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope.get("method") in ("GET", "HEAD", "OPTIONS"):
            await self.app(scope, receive, send)
            return
        ctype = next((v for k, v in scope.get("headers", []) if k == b"content-type"), b"")
        if b"json" not in ctype.lower():
            await self.app(scope, receive, send)
            return
        chunks: list[bytes] = []
        while True:
            message = await receive()
            if message["type"] != "http.request":
                return  # the client went away
            chunks.append(message.get("body", b""))
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        try:
            loads_finite(body)
        except NonFiniteNumberError as exc:
            detail = [
                {
                    "type": "finite_number",
                    "loc": ["body", *exc.loc],
                    "msg": NON_FINITE_MSG,
                    "input": exc.literal[:20],
                }
            ]
            await _send_json(send, 422, {"detail": detail})
            return
        except (ValueError, RecursionError):
            pass  # not JSON: FastAPI's own 422 (json_invalid)
        replayed = False

        async def replay() -> MutableMapping[str, Any]:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


async def _send_json(send: Send, status: int, obj: object) -> None:
    body = encode_json(obj)
    headers = [(b"content-type", b"application/json"), (b"content-length", b"%d" % len(body))]
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})


def validation_error_body(errors: Any) -> dict[str, Any]:
    """FastAPI's 422 body for ``errors``, made strict JSON whatever they hold (a NaN
    ``input`` becomes null, exception objects in ``ctx`` their text)."""
    from fastapi.encoders import jsonable_encoder

    try:
        detail = jsonable_encoder(errors)
    except Exception:  # an unencodable ctx: keep what names the field
        detail = [
            {"type": str(e.get("type")), "loc": list(e.get("loc", ())), "msg": str(e.get("msg"))}
            for e in errors
        ]
    clean: object = msgspec.json.decode(encode_json(detail))  # NaN -> null, objects -> text
    return {"detail": clean}
