"""Command line: ``impedance-lab <command>``.

Each command lives in its own module under ``server.cli`` and exposes
``register(subparsers)``, which adds its parser and sets ``func`` to a callable
``(args) -> int``. Modules are imported when the CLI starts, so a command's
heavy imports belong inside its ``func``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from server import __version__

# Order is the order shown by --help.
_COMMAND_MODULES: tuple[str, ...] = (
    "serve",
    "simulate",
    "features",
    "dataset",
    "train",
    "evaluate",
    "demo",
    "sweep",
    "analyze",
    "export",
    "users",
    "bench",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="impedance-lab",
        description="Experiment server and analysis tools for myoelectric impedance control.",
    )
    parser.add_argument("--version", action="version", version=f"impedance-lab {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMAND_MODULES:
        try:
            module = importlib.import_module(f"server.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"server.cli.{name}":
                continue  # command not built in this checkout
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except (ValueError, OSError) as exc:
        # Bad input (a file, a field, a value): one clear line, no traceback.
        print(f"impedance-lab {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
