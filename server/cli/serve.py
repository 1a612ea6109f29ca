"""``impedance-lab serve``: the experiment server (dashboard, participant task, observers).

Defaults need no hardware: the protocol's default source is the keyboard/mouse
virtual EMG (the participant page drives it), and the virtual participant can be
selected on the dashboard. A first run creates the data folder, the secret key,
``auth.sqlite`` and, when no clinician account exists, an ``admin`` account whose
random password is printed once. The command prints the dashboard URL and the
active participant link of the latest session, if there is one. Startup never
creates a participant link (a restart must not bring back a withdrawn one); it
says how to create one instead. The unscoped observer link is created (or an
active one reused) only with ``--observer-link`` (``startup_observer_link``).
"""

from __future__ import annotations

import argparse
import socket
import sys
from pathlib import Path
from typing import Any


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="run the experiment server (dashboard, task, observers)")
    p.add_argument("--host", help="address to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, help="port (default 8000)")
    p.add_argument("--data-dir", type=Path, help="data root (default sessions/)")
    p.add_argument(
        "--allow-lab-network",
        action="store_true",
        default=None,
        help="allow binding a non-loopback address (serving a lab network)",
    )
    p.add_argument("--protocols-dir", type=Path, help="folder of protocol files")
    p.add_argument("--viser-port", type=int, help="loopback port of the 3D view (0: any free)")
    p.add_argument("--no-3d", action="store_true", help="do not start the viser 3D view")
    p.add_argument("--ssl-certfile", type=Path, help="TLS certificate (PEM)")
    p.add_argument("--ssl-keyfile", type=Path, help="TLS private key (PEM)")
    p.add_argument(
        "--observer-link",
        action="store_true",
        default=None,
        help="create (or reuse) an observer link for any session and print it",
    )
    p.add_argument(
        "--engine",
        choices=("process", "inline"),
        help="where the engine runs: its own process (default, the measured configuration)"
        " or the web server's process",
    )
    p.add_argument(
        "--realtime-priority",
        type=int,
        metavar="N",
        help="SCHED_FIFO priority of the loop (default 10; 0: normal scheduling)",
    )
    p.add_argument(
        "--no-pin", action="store_true", help="do not pin the engine process to the last CPU"
    )
    p.set_defaults(func=run)


def settings_from_args(args: argparse.Namespace) -> Any:
    """Settings from the environment (IMPEDANCE_LAB_*), overridden by the options given."""
    from server.api import Settings

    fields = {
        "host": args.host,
        "port": args.port,
        "data_dir": args.data_dir,
        "allow_lab_network": args.allow_lab_network,
        "protocols_dir": args.protocols_dir,
        "viser_port": args.viser_port,
        "ssl_certfile": args.ssl_certfile,
        "ssl_keyfile": args.ssl_keyfile,
        "viser_enabled": False if args.no_3d else None,
        "startup_observer_link": getattr(args, "observer_link", None),
        "engine_mode": getattr(args, "engine", None),
        "pin_cpus": False if getattr(args, "no_pin", False) else None,
    }
    out = {k: v for k, v in fields.items() if v is not None}
    prio = getattr(args, "realtime_priority", None)
    if prio is not None:
        out["realtime_priority"] = prio if prio > 0 else None
    return Settings(**out)


def _display_host(host: str) -> str:
    if host in ("0.0.0.0", "::", ""):
        return socket.gethostname()
    return f"[{host}]" if ":" in host else host


def first_run(svc: Any) -> str | None:
    """Create the ``admin`` account if no account exists; returns its password (once)."""
    from server.api import generate_password

    if svc.accounts.count() > 0:
        return None
    password = generate_password()
    svc.accounts.add("admin", password, must_change=True)  # changed at the first login
    return password


def startup_links(
    svc: Any, base: str, *, observer_link: bool = False
) -> tuple[str | None, str | None]:
    """(observer URL or None, active participant URL of the latest session or None).

    Never creates a participant link. Creates the unscoped observer link only with
    ``observer_link`` (reusing an active one)."""
    links = svc.links
    observer_url = None
    if observer_link:
        observer = next(
            (x for x in links.list(role="observer") if x.active and not x.session_id), None
        )
        if observer is None:
            observer = links.create("observer", None, label="serve", created_by="serve")
        observer_url = f"{base}/observe/{observer.token}"
    sessions = sorted(svc.data_root.list_sessions(), key=lambda s: s.created_utc)
    participant_url = None
    if sessions:
        sid = sessions[-1].session_id
        active = [x for x in links.list(sid, role="participant") if x.active]
        if active:
            participant_url = f"{base}/p/{active[0].token}  (session {sid})"
    return observer_url, participant_url


def startup_lines(observer_url: str | None, participant_url: str | None) -> list[str]:
    """The observer and participant lines ``serve`` prints."""
    return [
        f"  observer:    {observer_url}"
        if observer_url
        else "  observer:    none printed; create a link on the dashboard (Links),"
        " or start with --observer-link",
        f"  participant: {participant_url}"
        if participant_url
        else "  participant: no active link; create one on the dashboard (Links)",
    ]


def run(args: argparse.Namespace) -> int:
    import uvicorn

    from server.api import create_app

    settings = settings_from_args(args)
    warnings = settings.check_bind()
    if (settings.ssl_certfile is None) != (settings.ssl_keyfile is None):
        raise ValueError("--ssl-certfile and --ssl-keyfile: give both or neither")
    app = create_app(settings)
    svc = app.state.services
    password = first_run(svc)
    scheme = "https" if settings.ssl_certfile else "http"
    base = f"{scheme}://{_display_host(settings.host)}:{settings.port}"
    observer_url, participant_url = startup_links(
        svc, base, observer_link=settings.startup_observer_link
    )
    out = sys.stdout
    for w in warnings:
        print(w, file=sys.stderr)
    print(f"impedance-lab serving {Path(settings.data_dir).resolve()}", file=out)
    rt = settings.realtime_priority
    print(
        f"  engine:      {'its own process' if settings.engine_mode == 'process' else 'inline'}"
        f", {'SCHED_FIFO ' + str(rt) if rt else 'normal scheduling'} (health on the dashboard)",
        file=out,
    )
    print(f"  dashboard:   {base}/dashboard", file=out)
    for line in startup_lines(observer_url, participant_url):
        print(line, file=out)
    if password is not None:
        print("  first run: created clinician account 'admin' with password", file=out)
        print(f"      {password}", file=out)
        print("    (shown once; you must change it when you first log in)", file=out)
    out.flush()
    config = uvicorn.Config(
        app,
        host=settings.host,
        port=settings.port,
        log_level="warning",
        ws_max_size=2 * settings.ws_max_message_bytes,
        ws_ping_interval=20.0,
        ws_ping_timeout=20.0,
        server_header=False,
        proxy_headers=settings.behind_tls_proxy,
        ssl_certfile=str(settings.ssl_certfile) if settings.ssl_certfile else None,
        ssl_keyfile=str(settings.ssl_keyfile) if settings.ssl_keyfile else None,
        timeout_graceful_shutdown=5,
    )
    uvicorn.Server(config).run()
    return 0
