"""``impedance-lab simulate``: run method M over an input file, write every signal."""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="run method M (MTUs, intent model, impedance controller, plant) over an input",
        description="Run the framework over normalised EMG inputs and write the trajectory "
        "(one row per 1 ms step, every signal of panels A-I).",
    )
    p.add_argument("--params", required=True, type=Path, help="MConfig JSON or trained M model")
    p.add_argument(
        "--activations", required=True, type=Path, help="CSV: t_s,e_ext,e_flex (normalised EMG)"
    )
    p.add_argument("--out", required=True, type=Path, help="trajectory CSV to write")
    p.add_argument("--plot", type=Path, help="PNG of the time-evolution panels A-I")
    p.add_argument("--q0-deg", type=float, default=0.0, help="initial joint angle [deg]")
    p.add_argument(
        "--readable", action="store_true", help="use the readable step instead of the kernel"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import math

    from server.intent import build_m_model, load_inputs_csv, load_m_config, simulate
    from server.kernels import simulate_batch

    config = load_m_config(args.params)
    _, e, row_dt = load_inputs_csv(args.activations)
    steps = round(row_dt / config.dt_s)
    if steps < 1 or abs(steps * config.dt_s - row_dt) > 1e-9:
        raise ValueError(
            f"{args.activations}: row interval {row_dt} s is not a multiple of "
            f"dt_s = {config.dt_s} s"
        )
    model = build_m_model(config)
    t0 = time.perf_counter()
    run_fn = simulate if args.readable else simulate_batch
    traj = run_fn(model, e, steps, q0_rad=math.radians(args.q0_deg))
    elapsed = time.perf_counter() - t0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    traj.write_csv(args.out)
    print(f"simulated {len(traj)} steps ({len(traj) * config.dt_s:.1f} s) in {elapsed:.2f} s")
    print(f"trajectory: {args.out}")
    c = traj.counters()
    print("counters: " + ", ".join(f"{k}={v}" for k, v in c.items()))
    if args.plot:
        from server.viz.figures_time import plot_time_evolution

        args.plot.parent.mkdir(parents=True, exist_ok=True)
        plot_time_evolution(traj, args.plot, title=f"method M: {args.activations.name}")
        print(f"figure: {args.plot}")
    return 0
