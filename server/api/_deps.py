"""FastAPI dependencies: who is asking (role), CSRF, links and validated session ids."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, HTTPException, Path, Request

from server.api._links import Link
from server.api._security import tokens_equal
from server.api._services import Services
from server.api._websessions import COOKIE_NAME, WebSession
from server.storage import SessionIdError, validate_session_id

CSRF_HEADER = "x-csrf-token"
CSRF_FIELD = "csrf_token"
_UNSET = object()


class LoginRequiredError(Exception):
    """A page needs a logged-in clinician: the handler redirects to /login."""


class PasswordChangeRequiredError(Exception):
    """The account still has its one-time password: the handler redirects to /password."""


PASSWORD_PATH = "/password"


def _one_time(request: Request, s: WebSession) -> bool:
    svc: Services = request.app.state.services
    return svc.accounts.must_change(s.user)


class LinkInvalidError(Exception):
    """A participant/observer link that is unknown, revoked or stale (HTML 410 page)."""

    def __init__(self, reason: str, status_code: int = 410) -> None:
        super().__init__(reason)
        self.status_code = status_code


def services(request: Request) -> Services:
    svc: Services = request.app.state.services
    return svc


Svc = Annotated[Services, Depends(services)]


def web_session(request: Request) -> WebSession | None:
    """The clinician's web session from the cookie (cached per request), or None."""
    cached = getattr(request.state, "web_session", _UNSET)
    if isinstance(cached, WebSession) or cached is None:
        return cached
    svc: Services = request.app.state.services
    found = svc.web_sessions.lookup(request.cookies.get(COOKIE_NAME))
    request.state.web_session = found
    return found


def clinician_api(request: Request) -> WebSession:
    s = web_session(request)
    if s is None:
        raise HTTPException(401, "log in as a clinician first")
    if _one_time(request, s):
        raise HTTPException(403, f"change the one-time password first ({PASSWORD_PATH})")
    return s


def clinician_page(request: Request) -> WebSession:
    s = web_session(request)
    if s is None:
        raise LoginRequiredError()
    if _one_time(request, s):
        raise PasswordChangeRequiredError()
    return s


def csrf_api(
    request: Request, session: Annotated[WebSession, Depends(clinician_api)]
) -> WebSession:
    """A state-changing JSON request: the ``X-CSRF-Token`` header must match the session."""
    if not tokens_equal(request.headers.get(CSRF_HEADER), session.csrf):
        raise HTTPException(403, "missing or wrong CSRF token (X-CSRF-Token header)")
    return session


async def csrf_form(
    request: Request, session: Annotated[WebSession, Depends(clinician_page)]
) -> WebSession:
    """A state-changing form post: the ``csrf_token`` field must match the session."""
    form = await request.form()
    if not tokens_equal(form.get(CSRF_FIELD), session.csrf):
        raise HTTPException(403, "missing or wrong CSRF token")
    return session


Clinician = Annotated[WebSession, Depends(clinician_api)]
ClinicianPage = Annotated[WebSession, Depends(clinician_page)]
ClinicianWrite = Annotated[WebSession, Depends(csrf_api)]


def _session_exists(svc: Services, session_id: str) -> bool:
    try:
        return (svc.data_root.session_path(session_id) / "session.sqlite").is_file()
    except (SessionIdError, OSError):
        return False


def link_for(svc: Services, token: str, role: str) -> Link:
    """The active link of ``token`` for ``role``; LinkInvalidError otherwise."""
    link = svc.links.by_token(token)
    if link is None or link.role != role:
        raise LinkInvalidError("This link is not valid.", 404)
    if not link.active:
        raise LinkInvalidError("This link has been withdrawn by the experimenter.")
    if link.session_id is not None and not _session_exists(svc, link.session_id):
        raise LinkInvalidError("The session of this link no longer exists.")
    return link


TokenPath = Annotated[str, Path(min_length=1, max_length=128)]


def participant_link(request: Request, token: TokenPath) -> Link:
    return link_for(request.app.state.services, token, "participant")


def observer_link(request: Request, token: TokenPath) -> Link:
    return link_for(request.app.state.services, token, "observer")


ParticipantLink = Annotated[Link, Depends(participant_link)]
ObserverLink = Annotated[Link, Depends(observer_link)]


def session_id_param(session_id: Annotated[str, Path(min_length=1, max_length=200)]) -> str:
    """A path segment that must be a valid session id (400 otherwise, never a path)."""
    try:
        return validate_session_id(session_id)
    except SessionIdError as exc:
        raise HTTPException(400, str(exc)) from None


SessionId = Annotated[str, Depends(session_id_param)]
