"""Login and logout of clinicians (HTML forms), and ``/api/me``.

The login form has a CSRF token too (login CSRF): a nonce in a
``SameSite=Strict`` cookie and its HMAC in the form. The nonce carries the time
it was issued (signed with it), so a form expires on the server after
``login_form_max_age_s`` whatever the browser keeps.

Failed logins are rate limited per (user name, client address) and per address,
see ``_ratelimit``; the attempt is charged before the password is checked.
Password checks (argon2) run in ``_pwcheck``'s bounded pool, never in the thread
pool of the sync routes; when it is full the login is refused with 503.
"""

from __future__ import annotations

import math
import re
import secrets
from dataclasses import dataclass
from typing import Annotated

from fastapi import APIRouter, Depends, Form, Request
from fastapi.responses import HTMLResponse, RedirectResponse, Response
from pydantic import BaseModel
from starlette.concurrency import run_in_threadpool

from server.api._deps import CSRF_FIELD, Clinician, Svc, csrf_form, web_session
from server.api._forms import form_page, secure_cookies, signed_in
from server.api._security import check_signature, sign
from server.api._websessions import COOKIE_NAME, WebSession
from server.runtime.commands import Role

router = APIRouter()

LOGIN_COOKIE = "il_login"
_SAFE_NEXT = re.compile(r"/(?!/)[A-Za-z0-9/_.~-]*(\?[A-Za-z0-9_=&.~-]*)?")
CLOSE_LOGGED_OUT = 4001
_NONCE = re.compile(r"(\d{1,12})\.([A-Za-z0-9_-]{22})")
BUSY_RETRY_S = 1


def safe_next(value: str | None) -> str:
    """A local path to go to after login (never another site); default the dashboard."""
    if value and len(value) <= 200 and _SAFE_NEXT.fullmatch(value):
        return value
    return "/dashboard"


def _login_page(
    request: Request,
    svc: Svc,
    *,
    next_path: str,
    error: str = "",
    status: int = 200,
    user: str = "",
    headers: dict[str, str] | None = None,
) -> Response:
    nonce = f"{int(svc.wall_clock())}.{secrets.token_urlsafe(16)}"
    context = {
        "csrf": sign(svc.secret, "login", nonce),
        "next": next_path,
        "user": user,
        "first_run": svc.accounts.count() == 0,
    }
    resp = form_page(
        request, svc, "login.html", context, error=error, status=status, headers=headers
    )
    resp.set_cookie(
        LOGIN_COOKIE,
        nonce,
        max_age=int(svc.settings.login_form_max_age_s),
        path="/login",
        httponly=True,
        samesite="strict",
        secure=secure_cookies(request, svc),
    )
    return resp


@router.get("/login", response_class=HTMLResponse, tags=["auth"])
def login_form(request: Request, svc: Svc, next: str | None = None) -> Response:
    """The clinician login page."""
    if web_session(request) is not None:
        return RedirectResponse(safe_next(next), status_code=303)
    return _login_page(request, svc, next_path=safe_next(next))


def nonce_fresh(svc: Svc, nonce: str) -> bool:
    """True if ``nonce`` is one of ours (format) and younger than the form's max age."""
    m = _NONCE.fullmatch(nonce)
    if m is None:
        return False
    age_s = svc.wall_clock() - int(m.group(1))
    return -60.0 <= age_s <= svc.settings.login_form_max_age_s  # a minute of clock skew


@dataclass(frozen=True, slots=True)
class _Outcome:
    """Result of one login attempt: ``ok``, or refused (``busy``: no free check slot;
    ``wait_s`` > 0: rate limited), or a wrong name or password."""

    ok: bool = False
    busy: bool = False
    wait_s: float = 0.0


async def _check_password(svc: Svc, user: str, address: str, password: str) -> _Outcome:
    """Charge the attempt, then check the password in the bounded pool."""
    pool = svc.password_checks
    if not pool.try_acquire():
        return _Outcome(busy=True)
    wait_s = svc.limiter.reserve(user, address)
    if wait_s > 0 or not user:
        pool.release()
        return _Outcome(wait_s=wait_s)
    ok = await pool.run_and_release(lambda: svc.accounts.verify(user, password))
    if ok:
        svc.limiter.success(user, address)
    return _Outcome(ok=ok)


@router.post("/login", response_class=HTMLResponse, tags=["auth"])
async def login(
    request: Request,
    svc: Svc,
    username: Annotated[str, Form(max_length=64)] = "",
    password: Annotated[str, Form(max_length=1024)] = "",
    csrf_token: Annotated[str, Form(max_length=128)] = "",
    next: Annotated[str, Form(max_length=200)] = "/dashboard",
) -> Response:
    """Check the name and password; on success set the session cookie and redirect."""
    next_path = safe_next(next)

    async def again(status: int, error: str, *, user: str = "", retry: str = "") -> Response:
        """The login form again, with ``error`` (and ``Retry-After: retry`` if given)."""
        headers = {"Retry-After": retry} if retry else None
        return await run_in_threadpool(
            _login_page, request, svc, next_path=next_path, status=status, user=user,
            error=error, headers=headers,
        )  # fmt: skip

    nonce = request.cookies.get(LOGIN_COOKIE, "")
    if not nonce_fresh(svc, nonce) or not check_signature(svc.secret, "login", nonce, csrf_token):
        return await again(403, "The form expired. Please try again.")
    user = username.strip().lower()
    address = request.client.host if request.client else "?"
    outcome = await _check_password(svc, user, address, password)
    if outcome.busy:
        busy = "The server is busy checking other logins. Please try again in a moment."
        return await again(503, busy, user=user, retry=str(BUSY_RETRY_S))
    if outcome.wait_s > 0:
        retry = str(max(1, math.ceil(outcome.wait_s)))
        wait = f"Too many failed attempts. Try again in {retry} s."
        return await again(429, wait, user=user, retry=retry)
    if not outcome.ok:
        return await again(401, "Wrong user name or password.", user=user)
    resp = await signed_in(request, svc, user, next_path)
    resp.delete_cookie(LOGIN_COOKIE, path="/login")
    return resp


@router.post("/logout", tags=["auth"])
def logout(
    request: Request, svc: Svc, session: Annotated[WebSession, Depends(csrf_form)]
) -> Response:
    """End the session (its websockets are closed too)."""
    svc.web_sessions.delete(session.key)
    svc.hub.close_where(
        lambda c: c.role == Role.CLINICIAN.value and c.key == session.key, CLOSE_LOGGED_OUT
    )
    resp = RedirectResponse("/login", status_code=303)
    resp.delete_cookie(COOKIE_NAME, path="/")
    return resp


class Me(BaseModel):
    user: str
    csrf_token: str
    csrf_field: str = CSRF_FIELD
    csrf_header: str = "X-CSRF-Token"


@router.get("/api/me", tags=["auth"])
def me(session: Clinician) -> Me:
    """The logged-in clinician and the CSRF token to send with state-changing requests."""
    return Me(user=session.user, csrf_token=session.csrf)
