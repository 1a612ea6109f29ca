"""``impedance-lab demo``: the in-silico study of M against B with virtual participants.

``--out`` is the data root: every participant's session is stored there as it runs
(so ``analyze`` and ``export`` work on them); the demo's own files (protocol,
synthesised datasets, analysis and report) go to ``<out>/demo/``. Running it again
with the same ``--out`` and settings continues a demo that was stopped. The
amputee-like participant follows the paper's amputee protocol (flexion-extension
training data only, the questionnaire every 10 trials; see ``server.demo``).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    from server.demo import DEFAULT_EVALUATIONS, DEFAULT_FIELD_PERCENT, DEFAULT_PX_PER_DEG

    p = sub.add_parser("demo", help="in-silico study: virtual participants, M vs B, report")
    p.add_argument("--participants", type=int, default=8, help="able-bodied participants")
    p.add_argument("--seed", type=int, default=0, help="seed of the participants")
    p.add_argument("--out", type=Path, required=True, help="data root of the sessions")
    p.add_argument(
        "--trials-per-block", type=int, default=40, help="trials per block (multiple of 4)"
    )
    p.add_argument(
        "--amputee",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="add one amputee-like participant, run as the paper's amputee (training"
        " data without ulnar-radial deviation, the questionnaire every 10 trials);"
        " reported, not tested",
    )
    p.add_argument(
        "--evaluations",
        type=int,
        default=DEFAULT_EVALUATIONS,
        help=f"training budget of M (default {DEFAULT_EVALUATIONS}; the paper: 5000)",
    )
    p.add_argument(
        "--strategy",
        choices=("mixed", "adapts_impedance", "keeps_low"),
        default="mixed",
        help="reaching strategy (mixed: odd participants adapt their impedance)",
    )
    # --paper-settings sets both the scale and the field, so it goes with neither
    # (checked in run: argparse's exclusive groups cannot say "A excludes B and C").
    p.add_argument(
        "--px-per-deg",
        type=float,
        default=None,
        metavar="X",
        help=f"screen scale in CSS px per degree, > 0 (default {DEFAULT_PX_PER_DEG}: where the"
        " shipped virtual participants tell the methods apart, docs/analysis.md; the paper"
        " does not give its scale); sets the contact distance of cursor and target in degrees",
    )
    p.add_argument(
        "--field-percent",
        type=float,
        default=None,
        metavar="P",
        help="force field of the force-field blocks in %% of the training's peak |tau_f|,"
        f" >= 0 (default {DEFAULT_FIELD_PERCENT:g}: the strength at which the shipped"
        " virtual participants' methods still differ in the field, docs/analysis.md;"
        " the paper: 80)",
    )
    p.add_argument(
        "--paper-settings",
        action="store_true",
        help="the base protocol's own screen scale and force field (paper.toml: 10 px/deg,"
        " 80 %%) instead of the demo's defaults; the other defaults are the paper's"
        " already (40 trials a block, 5000 evaluations)",
    )
    add_cluster_options(p)
    add_reuse_option(p)
    p.add_argument("--no-analysis", action="store_true", help="run the sessions only")
    p.set_defaults(func=run)


def add_cluster_options(p: argparse.ArgumentParser) -> None:
    """``--workers`` and ``--scheduler`` (the demo's and the sweep's)."""
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="worker processes of the embedded Dask cluster (default: the cores;"
        " 1: everything in this process)",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="a running Dask scheduler (e.g. tcp://host:8786) instead of the embedded"
        " cluster; its workers must see --out at the same path",
    )


def add_reuse_option(p: argparse.ArgumentParser) -> None:
    """``--no-training-reuse`` (the demo's and the sweep's)."""
    p.add_argument(
        "--no-training-reuse",
        action="store_true",
        help="train every session's models even when a training with the same inputs"
        " (dataset content, [training] settings, code) is stored in this --out already",
    )


def cluster_settings(args: argparse.Namespace) -> dict:
    out: dict = {"scheduler": args.scheduler}
    if args.workers is not None:
        out["workers"] = args.workers
    return out


def config_error(exc: Exception) -> ValueError:
    """A DemoConfig validation error as the option it came from."""
    err = exc.errors()[0]  # type: ignore[attr-defined]
    field = "--" + str(err["loc"][0]).replace("_", "-")
    return ValueError(f"{field}: {err['msg']}")


def run(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from server.demo import DEFAULT_FIELD_PERCENT, DEFAULT_PX_PER_DEG, DemoConfig, run_demo

    if args.paper_settings:
        options = (("--px-per-deg", args.px_per_deg), ("--field-percent", args.field_percent))
        given = [name for name, value in options if value is not None]
        if given:
            raise ValueError(
                f"--paper-settings: not with {' or '.join(given)} (it sets the scale and"
                " the field to the base protocol's)"
            )
        px_per_deg, field_percent = None, None
    else:
        px_per_deg = DEFAULT_PX_PER_DEG if args.px_per_deg is None else args.px_per_deg
        field_percent = DEFAULT_FIELD_PERCENT if args.field_percent is None else args.field_percent
    try:
        cfg = DemoConfig(
            out=args.out,
            participants=args.participants,
            amputee=args.amputee,
            seed=args.seed,
            trials_per_block=args.trials_per_block,
            evaluations=args.evaluations,
            strategy=args.strategy,
            px_per_deg=px_per_deg,
            field_percent=field_percent,
            analyze=not args.no_analysis,
            reuse_training=not args.no_training_reuse,
            **cluster_settings(args),
        )
    except ValidationError as exc:
        raise config_error(exc) from None
    run_demo(cfg, say=lambda line: print(line, flush=True))
    return 0
