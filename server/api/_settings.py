"""Server settings (pydantic-settings, environment prefix ``IMPEDANCE_LAB_``).

Every field can be set from the environment, e.g. ``IMPEDANCE_LAB_PORT=8080``;
the ``serve`` command overrides them from its options. Paths are relative to the
working directory unless absolute.
"""

from __future__ import annotations

import ipaddress
import os
import secrets
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

SECRET_KEY_NAME = "secret_key"
AUTH_DB_NAME = "auth.sqlite"
_REPO_ROOT = Path(__file__).resolve().parents[2]


class SettingsError(ValueError):
    """A server setting that cannot be used; the message names it."""


class Settings(BaseSettings):
    """Settings of the web server and of the engine it owns.

    ``allow_lab_network`` must be true to bind any address other than loopback:
    serving a lab network is an explicit choice (the server then warns when it
    runs without TLS, because cookies and tokens would cross the network in clear).
    """

    model_config = SettingsConfigDict(env_prefix="IMPEDANCE_LAB_", extra="ignore")

    host: str = "127.0.0.1"
    port: Annotated[int, Field(ge=0, le=65535)] = 8000
    data_dir: Path = Path("sessions")
    protocols_dir: Path = _REPO_ROOT / "protocols"
    web_dir: Path = _REPO_ROOT / "web"
    default_protocol: str = "paper.toml"
    allow_lab_network: bool = False
    # TLS is terminated by uvicorn when both are given (serve --ssl-*), or by a proxy
    # in front (then set behind_tls_proxy so cookies are marked Secure).
    ssl_certfile: Path | None = None
    ssl_keyfile: Path | None = None
    behind_tls_proxy: bool = False
    # viser (3D view for observers): loopback only; 0 picks a free port.
    viser_enabled: bool = True
    viser_port: Annotated[int, Field(ge=0, le=65535)] = 8081
    # serve: create (or reuse) an observer link for any session at startup and print it.
    startup_observer_link: bool = False
    # Host names the server answers to besides loopback and `host` (DNS-rebinding guard).
    allowed_hosts: tuple[str, ...] = ()
    # Extra origins accepted on websockets besides the server's own (scheme://host:port).
    allowed_origins: tuple[str, ...] = ()
    # Clinician web sessions [s].
    session_idle_s: Annotated[float, Field(gt=0)] = 8 * 3600.0
    session_max_s: Annotated[float, Field(gt=0)] = 24 * 3600.0
    # Login rate limit: after this many failures per (user, address), exponential backoff.
    login_free_failures: Annotated[int, Field(ge=1, le=100)] = 5
    login_max_backoff_s: Annotated[float, Field(gt=0)] = 900.0
    # ... and per client address, whatever the name (a flood of made-up names).
    login_free_failures_per_address: Annotated[int, Field(ge=1, le=10_000)] = 20
    # Password checks (argon2) running at once; more logins get 503 + Retry-After.
    login_max_concurrent_checks: Annotated[int, Field(ge=1, le=16)] = 2
    # A login form is accepted this long after it was served [s].
    login_form_max_age_s: Annotated[float, Field(ge=10, le=86_400)] = 900.0
    # argon2id cost (argon2-cffi defaults = RFC 9106 low-memory profile).
    argon2_time_cost: Annotated[int, Field(ge=1, le=20)] = 3
    argon2_memory_kib: Annotated[int, Field(ge=1024, le=4 * 1024 * 1024)] = 65536
    argon2_parallelism: Annotated[int, Field(ge=1, le=16)] = 4
    # Largest HTTP request body (JSON commands, forms) [bytes].
    max_body_bytes: Annotated[int, Field(ge=1024, le=64 << 20)] = 1 << 20
    # Websockets.
    ws_ping_interval_s: Annotated[float, Field(gt=0)] = 10.0
    ws_ping_timeout_s: Annotated[float, Field(gt=0)] = 30.0
    ws_queue_max: Annotated[int, Field(ge=1, le=100_000)] = 256
    ws_max_message_bytes: Annotated[int, Field(ge=256, le=1 << 20)] = 64 * 1024
    # Connection caps (server/api/_admission.py): the clinician and the open session's
    # participant are always admitted; everyone else shares ws_max_clients; observers
    # (websockets and 3D relays) at most ws_max_observers; any link ws_max_per_link.
    ws_max_clients: Annotated[int, Field(ge=1, le=10_000)] = 64
    ws_max_observers: Annotated[int, Field(ge=1, le=10_000)] = 32
    ws_max_per_link: Annotated[int, Field(ge=1, le=1_000)] = 8
    # The engine (docs/runtime.md, "The engine of serve"). "process": in a process of its
    # own, the configuration whose figures benchmarks/RESULTS.md reports (the loop shares
    # no GIL with uvicorn and the observers' encoding); "inline": in the web server's
    # process (debugging, profiling; it missed deadlines with 20 observers).
    engine_mode: Literal["process", "inline"] = "process"
    # SCHED_FIFO priority of the loop thread (the engine process's other threads run one
    # below); None: normal scheduling. Needs root or CAP_SYS_NICE: where refused, the
    # engine logs a warning, asks for nice -10 and runs anyway (health shows which).
    realtime_priority: Annotated[int, Field(ge=2, le=98)] | None = 10
    # With >= 2 CPUs and engine_mode "process": the engine process pinned to the last CPU
    # (its threads stay on one warm core; at real-time priority nothing ordinary can take
    # it). The web server is not pinned: confining it to the other CPU did not help the
    # loop and the observers got fewer frames (benchmarks/RESULTS.md).
    pin_cpus: bool = True

    @field_validator("host")
    @classmethod
    def _host_not_empty(cls, v: str) -> str:
        if not v.strip():
            raise ValueError("host: must not be empty")
        return v.strip()

    @property
    def tls(self) -> bool:
        """True when clients reach the server over HTTPS."""
        return self.behind_tls_proxy or (
            self.ssl_certfile is not None and self.ssl_keyfile is not None
        )

    @property
    def is_loopback(self) -> bool:
        return is_loopback_host(self.host)

    def check_bind(self) -> list[str]:
        """Raise SettingsError for a non-loopback bind without opt-in; return warnings."""
        if not self.is_loopback and not self.allow_lab_network:
            raise SettingsError(
                f"host: {self.host!r} is not a loopback address; serving a lab network"
                " needs --allow-lab-network (IMPEDANCE_LAB_ALLOW_LAB_NETWORK=1)"
            )
        warnings = []
        if not self.is_loopback and not self.tls:
            warnings.append(
                f"WARNING: serving {self.host}:{self.port} to the network WITHOUT TLS."
                " Passwords, session cookies and participant/observer links travel in"
                " clear text. Use --ssl-certfile/--ssl-keyfile or a TLS proxy."
            )
        return warnings

    @property
    def auth_db_path(self) -> Path:
        return Path(self.data_dir) / AUTH_DB_NAME

    @property
    def secret_key_path(self) -> Path:
        return Path(self.data_dir) / SECRET_KEY_NAME


def is_loopback_host(host: str) -> bool:
    """True for ``localhost`` and loopback IP literals (127.0.0.0/8, ::1)."""
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def load_secret_key(path: Path) -> bytes:
    """Read the server's secret key, creating it (32 random bytes, mode 0600) on first run.

    The key signs CSRF tokens of forms shown before login and on token pages.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        try:
            key = bytes.fromhex(path.read_text(encoding="ascii").strip())
        except (ValueError, UnicodeDecodeError):
            raise SettingsError(f"{path}: secret key file is not hex text; delete it") from None
        if len(key) < 32:
            raise SettingsError(f"{path}: secret key is shorter than 32 bytes; delete it") from None
        return key
    key = secrets.token_bytes(32)
    with os.fdopen(fd, "w", encoding="ascii") as fh:
        fh.write(key.hex() + "\n")
    return key
