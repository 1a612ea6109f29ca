"""``impedance-lab export SESSION --format csv|parquet|bids --out DIR``: export one session.

Streamed (a two-hour session does not have to fit in memory); see
``docs/storage.md`` for the files written and the units in ``metadata.json``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="export a session as csv, parquet or a BIDS-style layout")
    p.add_argument(
        "session",
        help="session id under --data-dir, or a session folder (or its session.sqlite),"
        " as for analyze",
    )
    p.add_argument("--format", choices=("csv", "parquet", "bids"), default="parquet")
    p.add_argument("--out", type=Path, required=True, help="output folder (created if missing)")
    p.add_argument("--data-dir", type=Path, default=Path("sessions"), help="data root")
    p.add_argument(
        "--chunk-rows", type=int, default=16_384, help="rows per streamed batch (memory bound)"
    )
    p.set_defaults(func=run)


def open_session_arg(session: str, data_dir: Path) -> Any:
    """The session named on the command line: a session folder (or its
    ``session.sqlite``) as given, else a session id under ``data_dir`` -- the same rule
    as ``analyze``."""
    from server.storage import DataRoot, SessionStore

    path = Path(session)
    if path.name == "session.sqlite" and path.is_file():
        path = path.parent
    if (path / "session.sqlite").is_file():
        return SessionStore.open(path)
    return DataRoot(data_dir, create=False).open_session(session)


def run(args: argparse.Namespace) -> int:
    from server.storage.export import export_session

    if args.chunk_rows < 1:
        raise ValueError(f"--chunk-rows must be >= 1, got {args.chunk_rows}")
    store = open_session_arg(args.session, args.data_dir)
    files = export_session(store, args.format, args.out, chunk_rows=args.chunk_rows)
    for f in files:
        print(f)
    print(f"exported session {store.session_id!r} as {args.format}: {len(files)} files")
    return 0
