"""The clinicians' HTML forms (login, password change): a form shown again with an
error and its status code, and the web session a successful form ends in (the
session cookie and the redirect)."""

from __future__ import annotations

from typing import Any

from fastapi import Request
from fastapi.responses import RedirectResponse, Response
from starlette.concurrency import run_in_threadpool

from server.api._deps import Svc
from server.api._websessions import COOKIE_NAME

__all__ = ["form_page", "secure_cookies", "signed_in"]


def secure_cookies(request: Request, svc: Svc) -> bool:
    """Whether cookies get ``Secure``: the server runs TLS, or the request came by HTTPS."""
    return svc.settings.tls or request.url.scheme == "https"


def form_page(
    request: Request,
    svc: Svc,
    template: str,
    context: dict[str, Any],
    *,
    error: str = "",
    status: int = 200,
    headers: dict[str, str] | None = None,
) -> Response:
    """``template`` rendered with ``context`` and ``error`` (shown above the form)."""
    return svc.templates.TemplateResponse(
        request, template, {**context, "error": error}, status_code=status, headers=headers
    )


async def signed_in(request: Request, svc: Svc, user: str, to_path: str) -> Response:
    """A new web session for ``user``, and the redirect to ``to_path`` that sets its
    cookie (strict same-site, HTTP only, ``session_max_s`` long)."""
    cookie, _ = await run_in_threadpool(svc.web_sessions.create, user)
    resp = RedirectResponse(to_path, status_code=303)
    resp.set_cookie(
        COOKIE_NAME,
        cookie,
        path="/",
        httponly=True,
        samesite="strict",
        secure=secure_cookies(request, svc),
        max_age=int(svc.settings.session_max_s),
    )
    return resp
