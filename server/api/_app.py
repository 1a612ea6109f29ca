"""The app factory: routers, middleware, and a lifespan that owns the Engine and the 3D view.

``create_app(settings, engine=None)``:

- builds the services (data root, ``auth.sqlite``, secret key, websockets hub);
- without ``engine``, the lifespan creates the real :class:`~server.runtime.Engine`
  publishing to the hub (and to the :class:`~server.viz.scene.ObserverScene` when
  viser is enabled), starts it and stops it on shutdown;
- with ``engine`` (tests, embedding), that engine is used and started/stopped by the
  lifespan too; pass ``hub=`` the :class:`Hub` it publishes to.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import RedirectResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.concurrency import run_in_threadpool
from starlette.middleware.trustedhost import TrustedHostMiddleware

from server import __version__
from server.api import (
    _routes_auth,
    _routes_dashboard,
    _routes_exports,
    _routes_figures,
    _routes_links,
    _routes_observer,
    _routes_participant,
    _routes_password,
    _routes_sessions,
    _ws,
)
from server.api._deps import (
    PASSWORD_PATH,
    LinkInvalidError,
    LoginRequiredError,
    PasswordChangeRequiredError,
    link_for,
)
from server.api._hub import Hub
from server.api._relays import relay_admission
from server.api._security import BodyLimitMiddleware, SecurityHeadersMiddleware
from server.api._services import Services, build_services
from server.api._settings import Settings
from server.api._strictjson import FiniteJsonMiddleware, json_response, validation_error_body
from server.api._wiring import default_engine
from server.runtime.ports import EngineAPI
from server.storage import DataRoot

_log = logging.getLogger(__name__)

# (settings, data root, hub as the publisher, 3D scene or None) -> the engine
EngineFactory = Callable[[Settings, DataRoot, Hub, Any], EngineAPI]

LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1", "[::1]")


def _start_scene(settings: Settings) -> Any:
    if not settings.viser_enabled:
        return None
    try:
        from server.viz.scene import ObserverScene

        return ObserverScene(port=settings.viser_port)
    except Exception:  # the dashboard and the task must work without the 3D view
        _log.exception("the observer 3D view (viser) could not start; observers get plots only")
        return None


def _allowed_hosts(settings: Settings) -> list[str]:
    hosts = [*LOOPBACK_HOSTS, settings.host, *settings.allowed_hosts]
    if not settings.is_loopback and not settings.allowed_hosts:
        return ["*"]  # a lab-network bind answers to whatever name the lab uses
    return list(dict.fromkeys(h.lower() for h in hosts))


def create_app(
    settings: Settings | None = None,
    engine: EngineAPI | None = None,
    *,
    hub: Hub | None = None,
    engine_factory: EngineFactory | None = None,
    scene: Any = None,
    wall_clock: Callable[[], float] | None = None,
    monotonic_clock: Callable[[], float] | None = None,
) -> FastAPI:
    """Build the web app (see the module docstring). Clocks are injectable for tests."""
    settings = settings or Settings()
    svc = build_services(settings, hub=hub, wall_clock=wall_clock, monotonic_clock=monotonic_clock)

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        svc.hub.attach(asyncio.get_running_loop())
        own_scene = scene is None and engine is None
        if own_scene:
            svc.scene = await run_in_threadpool(_start_scene, settings)
        if engine is not None:
            svc.engine = engine
        else:
            factory = engine_factory or default_engine
            svc.engine = factory(settings, svc.data_root, svc.hub, svc.scene)
        await run_in_threadpool(svc.engine.start)
        try:
            yield
        finally:
            svc.hub.detach()
            await run_in_threadpool(svc.engine.stop)
            if own_scene and svc.scene is not None:
                await run_in_threadpool(svc.scene.close)
                svc.scene = None

    app = FastAPI(
        title="impedance-lab",
        version=__version__,
        description="Experiment server: clinician dashboard, participant task, observers.",
        lifespan=lifespan,
        docs_url=None,  # Swagger UI loads from a CDN: not here. The schema is at /openapi.json.
        redoc_url=None,
    )
    app.state.services = svc
    svc.scene = scene
    if engine is not None:
        svc.engine = engine

    @app.exception_handler(LoginRequiredError)
    async def _login_required(request: Request, exc: LoginRequiredError) -> Response:
        path = request.url.path
        return RedirectResponse(f"/login?next={path}", status_code=303)

    @app.exception_handler(PasswordChangeRequiredError)
    async def _password_change(request: Request, exc: PasswordChangeRequiredError) -> Response:
        return RedirectResponse(PASSWORD_PATH, status_code=303)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError) -> Response:
        # FastAPI's default handler fails (500) on an error holding NaN: strict JSON here.
        return json_response(validation_error_body(exc.errors()), status_code=422)

    @app.exception_handler(LinkInvalidError)
    async def _link_invalid(request: Request, exc: LinkInvalidError) -> Response:
        return svc.templates.TemplateResponse(
            request,
            "message.html",
            {"title": "Link not valid", "text": str(exc) + " Please ask the experimenter."},
            status_code=exc.status_code,
        )

    for module in (
        _routes_auth,
        _routes_password,
        _routes_dashboard,
        _routes_sessions,
        _routes_links,
        _routes_exports,
        _routes_figures,
        _routes_participant,
        _routes_observer,
        _ws,
    ):
        app.include_router(module.router)
    _mount_viser_relay(app, svc)
    static = Path(settings.web_dir) / "static"
    app.mount("/static", StaticFiles(directory=str(static)), name="static")
    app.add_middleware(FiniteJsonMiddleware)  # inside the body limit: reads the body whole
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_body_bytes)
    app.add_middleware(SecurityHeadersMiddleware, hsts=settings.tls)
    app.add_middleware(TrustedHostMiddleware, allowed_hosts=_allowed_hosts(settings))
    return app


def _mount_viser_relay(app: FastAPI, svc: Services) -> None:
    from server.viz.relay import viser_relay_router

    def authorize(token: str) -> bool:
        try:
            link_for(svc, token, "observer")
        except LinkInvalidError:
            return False
        return True

    app.include_router(
        viser_relay_router(lambda: svc.viser_port, authorize, admit=relay_admission(svc))
    )
