"""Everything a request handler needs, built once per app (``app.state.services``)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from argon2 import PasswordHasher
from starlette.templating import Jinja2Templates

from server.api._accounts import AccountStore
from server.api._authdb import AuthDb
from server.api._hub import Hub
from server.api._links import LinkStore
from server.api._pwcheck import PasswordCheckPool
from server.api._ratelimit import LoginRateLimiter
from server.api._replies import CommandReplies
from server.api._settings import Settings, load_secret_key
from server.api._websessions import WebSessionStore
from server.runtime.ports import EngineAPI
from server.storage import DataRoot


@dataclass
class Services:
    settings: Settings
    secret: bytes
    db: AuthDb
    accounts: AccountStore
    web_sessions: WebSessionStore
    links: LinkStore
    limiter: LoginRateLimiter
    hub: Hub
    templates: Jinja2Templates
    data_root: DataRoot
    password_checks: PasswordCheckPool
    wall_clock: Callable[[], float] = time.time
    # Answers of commands a page may send again after a reconnect (by idempotency key).
    replies: CommandReplies = field(default_factory=CommandReplies)
    # The engine (``EngineAPI``), set by the app's lifespan; ``engine`` below reads it.
    engine_or_none: EngineAPI | None = None
    scene: Any = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def engine(self) -> EngineAPI:
        """The running engine; RuntimeError before the app's lifespan has set it."""
        if self.engine_or_none is None:
            raise RuntimeError("the engine is not set up yet")
        return self.engine_or_none

    @engine.setter
    def engine(self, engine: EngineAPI | None) -> None:
        self.engine_or_none = engine

    @property
    def viser_port(self) -> int | None:
        scene = self.scene
        return None if scene is None else int(scene.port)


def build_services(
    settings: Settings,
    *,
    hub: Hub | None = None,
    wall_clock: Any = None,
    monotonic_clock: Any = None,
) -> Services:
    """Open (creating on first run) the data root, auth database and secret key."""
    data_root = DataRoot(settings.data_dir)
    secret = load_secret_key(settings.secret_key_path)
    db = AuthDb(settings.auth_db_path)
    hasher = PasswordHasher(
        time_cost=settings.argon2_time_cost,
        memory_cost=settings.argon2_memory_kib,
        parallelism=settings.argon2_parallelism,
    )
    ws_kwargs = {"clock": wall_clock} if wall_clock is not None else {}
    rl_kwargs = {"clock": monotonic_clock} if monotonic_clock is not None else {}
    templates = Jinja2Templates(directory=str(Path(settings.web_dir) / "templates"))
    templates.env.autoescape = True
    return Services(
        settings=settings,
        secret=secret,
        db=db,
        accounts=AccountStore(db, hasher),
        web_sessions=WebSessionStore(
            db, idle_s=settings.session_idle_s, max_s=settings.session_max_s, **ws_kwargs
        ),
        links=LinkStore(db),
        limiter=LoginRateLimiter(
            settings.login_free_failures,
            settings.login_max_backoff_s,
            address_free_failures=settings.login_free_failures_per_address,
            **rl_kwargs,
        ),
        hub=hub or Hub(),
        templates=templates,
        data_root=data_root,
        password_checks=PasswordCheckPool(settings.login_max_concurrent_checks),
        wall_clock=wall_clock or time.time,
    )
