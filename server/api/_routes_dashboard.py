"""The clinician's dashboard page and the root redirect; a public health check."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse, JSONResponse, RedirectResponse, Response
from starlette.concurrency import run_in_threadpool

from server.api._deps import CSRF_FIELD, ClinicianPage, ClinicianWrite, Svc, web_session
from server.runtime import CommandResult, EngineProcess

router = APIRouter()


@router.get("/", include_in_schema=False)
def root(request: Request) -> Response:
    target = "/dashboard" if web_session(request) is not None else "/login"
    return RedirectResponse(target, status_code=303)


@router.get("/dashboard", response_class=HTMLResponse, tags=["clinician"])
def dashboard(request: Request, svc: Svc, session: ClinicianPage) -> Response:
    """The clinician dashboard (live state over ``/ws/clinician``)."""
    return svc.templates.TemplateResponse(
        request,
        "dashboard.html",
        {
            "user": session.user,
            "csrf": session.csrf,
            "csrf_field": CSRF_FIELD,
            "tls": svc.settings.tls,
            "loopback": svc.settings.is_loopback,
        },
    )


@router.post("/api/engine/restart", tags=["clinician"], responses={409: {}})
async def restart_engine(svc: Svc, _: ClinicianWrite) -> Response:
    """Start a new engine process and reopen the session that was open (after the engine
    process died: the dashboard's "Restart engine"). 409 with the reason if it cannot."""
    engine = svc.engine
    if not isinstance(engine, EngineProcess):
        refused = CommandResult(
            ok=False,
            message="the engine runs inside the web server (engine_mode inline):"
            " restart the server instead",
        )
        return JSONResponse(refused.model_dump(mode="json"), status_code=409)
    result = await run_in_threadpool(engine.restart)
    return JSONResponse(result.model_dump(mode="json"), status_code=200 if result.ok else 409)


@router.get("/api/health", tags=["public"])
def health() -> dict[str, bool]:
    """Liveness probe (no authentication, no information)."""
    return {"ok": True}
