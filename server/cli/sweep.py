"""``impedance-lab sweep``: the in-silico study over a grid of protocol settings.

``--set KEY=V1,V2,...`` (repeatable) names a setting and its values; the grid is
every combination, each run for every ``--seeds`` seed with ``--participants``
virtual participants. KEY: ``trials_per_block``, ``evaluations`` (M's training
budget), ``b_max_iter``, ``px_per_deg``, or any protocol setting by dotted path
(``screen.px_per_deg``, ``blocks.*.force_field.magnitude_percent`` for the force
field's scale, ``task.dwell_s``, ...). Unknown keys are refused by name. Writes
``sweep.csv``, ``sweep_sr.png`` and ``report.html`` into ``--out`` (see
``server.demo`` and docs/analysis.md). The same command on the same ``--out``
continues a stopped sweep. A session whose training inputs equal a training already
stored in ``--out/trainings/`` gets that model instead of training again (exact;
``--no-training-reuse`` trains every session).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .demo import add_cluster_options, add_reuse_option, cluster_settings, config_error


def register(sub: argparse._SubParsersAction) -> None:
    from server.demo import DEFAULT_EVALUATIONS

    p = sub.add_parser("sweep", help="in-silico study over a grid of protocol settings")
    p.add_argument(
        "--set",
        dest="settings",
        action="append",
        required=True,
        metavar="KEY=V1,V2,...",
        help="a setting and its values (repeatable; the grid is every combination)",
    )
    p.add_argument("--seeds", default="0", help="comma-separated participant seeds (default 0)")
    p.add_argument("--participants", type=int, default=4, help="able-bodied participants")
    p.add_argument("--out", type=Path, required=True, help="folder of the sweep")
    p.add_argument("--trials-per-block", type=int, default=40, help="unless swept")
    p.add_argument(
        "--evaluations",
        type=int,
        default=DEFAULT_EVALUATIONS,
        help=f"M's training budget unless swept (default {DEFAULT_EVALUATIONS})",
    )
    p.add_argument(
        "--amputee",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="add the amputee-like participant to every point (reported, not tested)",
    )
    p.add_argument(
        "--strategy", choices=("mixed", "adapts_impedance", "keeps_low"), default="mixed"
    )
    p.add_argument(
        "--no-point-reports",
        action="store_true",
        help="skip each point's HTML analysis report (the figures take most of the analysis)",
    )
    add_cluster_options(p)
    add_reuse_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from server.demo import DemoConfig, DemoSettingsError, Sweep, parse_setting, run_sweep

    settings: dict = {}
    for text in args.settings:
        key, values = parse_setting(text)
        if key in settings:
            raise DemoSettingsError(f"--set {key}: given twice")
        settings[key] = values
    try:
        seeds = tuple(int(s) for s in args.seeds.split(","))
    except ValueError:
        raise ValueError(f"--seeds: comma-separated integers, got {args.seeds!r}") from None
    try:
        base = DemoConfig(
            out=args.out,
            participants=args.participants,
            amputee=args.amputee,
            trials_per_block=args.trials_per_block,
            evaluations=args.evaluations,
            strategy=args.strategy,
            reuse_training=not args.no_training_reuse,
            **cluster_settings(args),
        )
    except ValidationError as exc:
        raise config_error(exc) from None
    run_sweep(
        Sweep(settings, seeds, base),
        say=lambda line: print(line, flush=True),
        point_reports=not args.no_point_reports,
    )
    return 0
