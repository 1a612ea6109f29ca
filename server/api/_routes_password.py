"""Changing a clinician's password; required at the first login with a one-time one.

    GET  /password    the form (current password, new password twice)
    POST /password    change it (CSRF field of the web session)

An account created with a one-time password (``impedance-lab serve`` on the first
run) reaches no other clinician page or API until it is changed: the dependencies in
``_deps`` redirect pages here and refuse API calls with 403. Changing the password
ends every web session of the account; the one doing the change gets a new one.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Form, Request
from fastapi.responses import HTMLResponse, RedirectResponse, Response
from starlette.concurrency import run_in_threadpool

from server.api._accounts import AccountError, validate_password
from server.api._deps import CSRF_FIELD, PASSWORD_PATH, Svc, web_session
from server.api._forms import form_page, signed_in
from server.api._security import tokens_equal
from server.api._websessions import WebSession

router = APIRouter(tags=["auth"])


def _form(
    request: Request, svc: Svc, session: WebSession, error: str = "", status: int = 200
) -> Response:
    context = {
        "user": session.user,
        "csrf": session.csrf,
        "csrf_field": CSRF_FIELD,
        "one_time": svc.accounts.must_change(session.user),
    }
    return form_page(request, svc, "change_password.html", context, error=error, status=status)


@router.get(PASSWORD_PATH, response_class=HTMLResponse)
def password_form(request: Request, svc: Svc) -> Response:
    """The password change form (the only clinician page of a one-time password)."""
    session = web_session(request)
    if session is None:
        return RedirectResponse(f"/login?next={PASSWORD_PATH}", status_code=303)
    return _form(request, svc, session)


@router.post(PASSWORD_PATH, response_class=HTMLResponse)
async def change_password(
    request: Request,
    svc: Svc,
    current: Annotated[str, Form(max_length=1024)] = "",
    new: Annotated[str, Form(max_length=1024)] = "",
    repeat: Annotated[str, Form(max_length=1024)] = "",
    csrf_token: Annotated[str, Form(max_length=128)] = "",
) -> Response:
    """Check the current password, set the new one, log in again with a new session."""
    session = web_session(request)
    if session is None:
        return RedirectResponse(f"/login?next={PASSWORD_PATH}", status_code=303)
    if not tokens_equal(csrf_token, session.csrf):
        return _form(request, svc, session, "The form expired. Please try again.", 403)
    if not await run_in_threadpool(svc.accounts.verify, session.user, current):
        return _form(request, svc, session, "The current password is wrong.", 401)
    if new != repeat:
        return _form(request, svc, session, "The new passwords differ.", 422)
    if new == current:
        return _form(request, svc, session, "Choose a password other than the current one.", 422)
    try:
        validate_password(new)
        await run_in_threadpool(svc.accounts.set_password, session.user, new)
    except AccountError as exc:
        return _form(request, svc, session, str(exc).replace("password: ", "New password: "), 422)
    return await signed_in(request, svc, session.user, "/dashboard")
