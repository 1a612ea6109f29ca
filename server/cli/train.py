"""``impedance-lab train``: train method M (simulated annealing) or B (MLP + PD) offline.

    impedance-lab train --dataset DIR --method M|B [--signal q_f|q_r] [--seed N]
                        [--evaluations N] --out MODEL.json

The bounds file is validated first, then the dataset (structure before any feature
is computed); then the training runs with a progress bar on stderr. See
docs/training.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

# The start point shipped with the project (docs/training.md §4, "Start point").
DEFAULT_START = Path(__file__).resolve().parents[2] / "protocols" / "mtu_start.toml"
DEFAULT_PROTOCOL = DEFAULT_START.with_name("paper.toml")  # the training step's default


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train",
        help="train method M (MTU parameters, simulated annealing) or B (MLP) on a dataset",
        description="Train on a training dataset (session folder or csv/parquet export); "
        "writes a JSON model file (no pickle).",
    )
    p.add_argument("--dataset", required=True, type=Path, help="session or export folder")
    p.add_argument("--method", required=True, choices=("M", "B"))
    p.add_argument("--out", required=True, type=Path, help="model JSON to write")
    p.add_argument(
        "--signal",
        choices=("q_f", "q_r"),
        default="q_f",
        help="M: cost on the plant (q_f, the paper) or on the intent model (q_r)",
    )
    p.add_argument("--seed", type=int, default=0, help="annealer (M) or MLP (B) seed")
    p.add_argument("--evaluations", type=int, default=5000, help="M: evaluation budget")
    p.add_argument("--preset", default="default", help="M: annealing preset (default|paper)")
    p.add_argument(
        "--bounds",
        type=Path,
        default=Path("protocols/mtu_bounds.toml"),
        help="M: MTU parameter bounds (TOML)",
    )
    p.add_argument(
        "--start",
        default=None,
        help="M: where the annealing starts: a start file (TOML) or M model file (JSON), "
        "'default' (the model's default MTU parameters) or 'random' "
        "(default: the project's protocols/mtu_start.toml)",
    )
    p.add_argument(
        "--out-start",
        type=Path,
        default=None,
        help="M: also write the trained parameters as a start file (TOML) for later trainings",
    )
    p.add_argument(
        "--step-ms",
        type=float,
        default=None,
        help="M: integration step of the cost evaluations [ms] (default: protocols/paper.toml's "
        "[training.m] step_ms; 1 = the paper's step); the model always runs at 1 ms",
    )
    p.add_argument("--threads", type=int, default=2, help="M: threads for the cost")
    p.add_argument(
        "--restarts",
        type=int,
        default=1,
        help="M: independent annealing chains in parallel threads sharing the budget",
    )
    p.add_argument("--split-seed", type=int, default=0, help="seed of the split by trial")
    p.add_argument("--train-fraction", type=float, default=0.6, help="share of training trials")
    p.add_argument("--lags", type=int, default=1, help="B: feature windows stacked (>= 1)")
    p.add_argument(
        "--damping",
        choices=("paper", "critical"),
        default="paper",
        help="B: PD damping option of DESIGN §3.7",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from server.control import PdGains
    from server.protocol import load_bounds
    from server.training import (
        BSettings,
        MSettings,
        TextProgressBar,
        load_dataset,
        preset,
        start_option,
        train_b,
        train_m,
        write_model,
    )

    if args.evaluations < 1:
        raise ValueError(f"--evaluations: must be >= 1, got {args.evaluations}")
    if args.threads < 1:
        raise ValueError(f"--threads: must be >= 1, got {args.threads}")
    if not 1 <= args.restarts <= args.evaluations // 2:
        raise ValueError(f"--restarts: must be in 1..{args.evaluations // 2}, got {args.restarts}")
    bounds = load_bounds(args.bounds) if args.method == "M" else None
    if args.method == "M":
        update = {"seed": args.seed, "max_evaluations": args.evaluations}
        if args.start is None:
            args.start = str(DEFAULT_START)
        update["start"], start = start_option(args.start)
        anneal = preset(args.preset).model_copy(update=update)
        if args.step_ms is None:
            from server.protocol import load_protocol

            args.step_ms = load_protocol(DEFAULT_PROTOCOL).training.m.step_ms
        m_settings = MSettings(
            step_ms=args.step_ms,
            signal=args.signal,
            anneal=anneal,
            threads=args.threads,
            restarts=args.restarts,
            start=start,
        )
    else:
        b_settings = BSettings(
            seed=args.seed, n_lags=args.lags, gains=PdGains(damping=args.damping)
        )
    ds = load_dataset(args.dataset, train_fraction=args.train_fraction, split_seed=args.split_seed)
    print(
        f"dataset {ds.path} ({ds.source}, sha256 {ds.sha256[:12]}): {len(ds.trials)} trials, "
        f"{len(ds.split.train)} training / {len(ds.split.validation)} validation",
        file=sys.stderr,
    )
    if args.method == "M":
        bar = None if args.quiet else TextProgressBar()
        doc = train_m(ds, bounds, m_settings, progress=bar)  # type: ignore[arg-type]
        ev = doc["evaluation"]
        tr, va = ev["train"], ev["validation"]
        print(
            f"M ({args.signal}): cost {doc['history']['best_cost']:.4f} rad after "
            f"{doc['optimiser']['evaluations']} evaluations in {doc['wall_time_s']:.1f} s"
        )
    else:
        doc = train_b(ds, b_settings)
        tr, va = doc["evaluation"]["train"], doc["evaluation"]["validation"]
        print(f"B: MLP {doc['training']['sklearn']['n_iter']} epochs, {doc['wall_time_s']:.1f} s")
    from server.training import trivial_rmse

    triv = trivial_rmse(ds)
    print(
        f"RMSE q_f train {tr['rmse_q_f_rad']:.4f} / validation {va['rmse_q_f_rad']:.4f} rad; "
        f"q_r {tr['rmse_q_r_rad']:.4f} / {va['rmse_q_r_rad']:.4f} rad; "
        f"trivial {triv['train']['rmse_rad']:.4f} / {triv['validation']['rmse_rad']:.4f} rad"
    )
    write_model(doc, args.out)
    print(f"model: {args.out}")
    if args.method == "M" and args.out_start is not None:
        from server.training import start_from_model, start_toml

        source = (
            f"impedance-lab train --method M --seed {args.seed} --evaluations "
            f"{args.evaluations} --start {args.start} on dataset {ds.sha256[:12]} "
            f"(validation RMSE of q_f {va['rmse_q_f_rad']:.4f} rad)"
        )
        args.out_start.write_text(start_toml(start_from_model(doc, source)), encoding="utf-8")
        print(f"start file: {args.out_start}")
    return 0
