"""Training method M: the whole simulated annealing on the default dataset.

    impedance-lab bench train [--dataset DIR] [--evaluations 5000] [--threads 2]
                              [--preset default|paper] [--readable-rows 50] [--out M.json]

Default dataset: ``synthesize_dataset(seed=0, profile="able")`` (the same as
``impedance-lab dataset synth --seed 0``) in a temporary folder. Prints the kernel's
cost per evaluation (1 and N threads), the ratio against the readable framework
(``server.intent.simulate``) over 20 evaluations on a slice of ``--readable-rows``
feature rows of the first training trial (the readable step runs at ~10^4 steps/s,
so 20 whole-training-set evaluations would take minutes), then the whole training
with its wall and CPU time, evaluations per second and where the time goes.
Goal (issues 5, 16): the paper's 5000 evaluations in under 60 s wall on a 2-core
machine; a smaller ``--evaluations`` run is projected to 5000. Headline last.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path


def _dataset(path: str | None) -> Path:
    if path:
        return Path(path)
    from server.participants import synthesize_dataset

    out = Path(tempfile.mkdtemp(prefix="bench_train_")) / "able0"
    synthesize_dataset(out, 0, "able")
    return out


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="impedance-lab bench train")
    ap.add_argument("--dataset", help="dataset folder (default: synthesise able, seed 0)")
    ap.add_argument("--evaluations", type=int, default=5000)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--restarts", type=int, default=1)
    ap.add_argument("--preset", default="default")
    ap.add_argument("--readable-rows", type=int, default=50)
    ap.add_argument("--readable-evaluations", type=int, default=20)
    ap.add_argument("--bounds", default="protocols/mtu_bounds.toml")
    ap.add_argument(
        "--start",
        default="protocols/mtu_start.toml",
        help="where the annealing starts: a start file, an M model, 'default' or 'random'",
    )
    ap.add_argument("--out", help="also write the trained model JSON here")
    args = ap.parse_args(argv)

    from server.intent import build_m_model, simulate
    from server.kernels import simulate_batch
    from server.protocol import load_bounds
    from server.training import (
        MObjective,
        MSettings,
        TextProgressBar,
        load_dataset,
        m_rows,
        parameter_space,
        preset,
        start_option,
        train_m,
    )

    t0 = time.perf_counter()
    folder = _dataset(args.dataset)
    ds = load_dataset(folder)
    print(f"dataset {folder}: loaded in {time.perf_counter() - t0:.1f} s, sha256 {ds.sha256[:12]}")
    bounds = load_bounds(args.bounds)
    kind, start = start_option(args.start)
    settings = MSettings(
        anneal=preset(args.preset).model_copy(
            update={"max_evaluations": args.evaluations, "start": kind}
        ),
        threads=args.threads,
        restarts=args.restarts,
        start=start,
    )
    print(f"start: {args.start}")
    model = build_m_model(settings.base)
    space = parameter_space(bounds, settings.base)
    rows = m_rows(ds, "train")
    n_rows = int(rows.q_rad.shape[0])
    steps = n_rows * 40
    print(
        f"training split: {len(rows.positions)} trials, {n_rows} feature rows, "
        f"{steps * 1e-3:.1f} s simulated = {steps} steps of 1 ms per evaluation"
    )
    print(f"cores visible: {os.cpu_count()}; load average {os.getloadavg()[0]:.2f}")

    x0 = space.from_p(model.p)
    for th in sorted({1, args.threads}):
        with MObjective(model, rows, space, threads=th) as f:
            f(x0)  # compile or load the cache
            t1, c1 = time.perf_counter(), time.process_time()
            for _ in range(5):
                f(x0)
            w_eval = (time.perf_counter() - t1) / 5
            cpu = (time.process_time() - c1) / 5
        print(
            f"cost at the default point, {th} thread(s): {w_eval * 1e3:8.1f} ms/evaluation "
            f"wall, {cpu * 1e3:8.1f} ms CPU; {w_eval / steps * 1e9:5.0f} ns/trial-step wall, "
            f"{cpu / steps * 1e9:5.0f} CPU"
        )

    e = rows.e[: args.readable_rows]
    q0 = float(rows.q_rad[0])
    simulate_batch(model, e[:2], 40, q0_rad=q0)
    k = args.readable_evaluations
    t1 = time.perf_counter()
    for _ in range(k):
        simulate_batch(model, e, 40, q0_rad=q0)
    t_kernel = (time.perf_counter() - t1) / k
    t1 = time.perf_counter()
    for _ in range(k):
        simulate(model, e, 40, q0_rad=q0)
    t_read = (time.perf_counter() - t1) / k
    ratio = t_read / t_kernel
    print(
        f"readable vs kernel, {k} evaluations of {e.shape[0] * 40} steps: readable "
        f"{t_read / (e.shape[0] * 40) * 1e9:.0f} ns/step, kernel "
        f"{t_kernel / (e.shape[0] * 40) * 1e9:.0f} ns/step: ratio {ratio:.0f}x"
    )
    print(
        f"  a readable evaluation of the training split would take "
        f"~{t_read / e.shape[0] * n_rows:.0f} s"
    )

    t1, c1 = time.perf_counter(), time.process_time()
    doc = train_m(ds, bounds, settings, progress=TextProgressBar())
    wall, cpu = time.perf_counter() - t1, time.process_time() - c1
    if args.out:
        from server.training import write_model

        write_model(doc, args.out)
        print(f"model: {args.out}")
    n_eval = doc["optimiser"]["evaluations"]
    ev = doc["evaluation"]
    print(f"load average after the training: {os.getloadavg()[0]:.2f}")
    print(
        f"training: {n_eval} evaluations in {wall:.1f} s wall ({cpu:.1f} s CPU): "
        f"{n_eval / wall:.1f} evaluations/s; best cost {doc['history']['best_cost']:.4f} rad, "
        f"validation RMSE q_f {ev['validation']['rmse_q_f_rad']:.4f} rad"
    )
    best = doc["history"]["costs"]
    marks = [k for k in (250, 500, 1000, 2000, 3000) if k < len(best)]
    print(
        "best training cost by evaluations: "
        + ", ".join(f"{k}: {min(best[:k]):.4f}" for k in marks)
        + f", {len(best)}: {min(best):.4f} rad (the annealing schedule does not depend on "
        "the budget: a run with a smaller budget stops at these)"
    )
    ns = wall / (n_eval * steps) * 1e9
    print(
        f"where the time goes: {n_eval} evaluations x {steps * 1e-3:.1f} s simulated x "
        f"{ns:.0f} ns per 1 ms step (wall, {args.threads} threads) = {wall:.0f} s; CPU "
        f"{cpu / (n_eval * steps) * 1e9:.0f} ns per trial-step (the whole process: "
        "kernel, annealer, threads)"
    )
    # The goal (issue 16) is for the paper's 5000 evaluations; a smaller --evaluations
    # run is projected at its measured rate. CPU / cores is the wall time the same work
    # would take with both cores free (the shared machine's wall time is not).
    goal, paper = 60.0, 5000
    wall_p, cpu_p = wall * paper / n_eval, cpu * paper / n_eval
    cores = os.cpu_count() or 1
    print(
        f"projected to {paper} evaluations: {wall_p:.0f} s wall at this run's rate, "
        f"{cpu_p:.0f} s CPU = {cpu_p / cores:.0f} s wall on {cores} free cores"
    )
    if wall_p > goal:
        print(
            f"over budget by {wall_p / goal:.1f}x ({cpu_p / cores / goal:.1f}x on free cores). "
            f"60 s for {paper} evaluations needs {goal / (paper * steps) * 1e9:.0f} ns wall "
            "per trial-step. Options (not applied; the budget is the paper's): a shorter "
            "training split (fewer or shorter trials), a coarser training step (dt 2 ms "
            "halves the steps; the l_CE integrator is implicit), an early stop on a "
            "stalled best cost, or more cores (the cost splits by trial)."
        )
    print(
        f"train M: {n_eval} evaluations in {wall:.1f} s wall, {cpu:.1f} s CPU, "
        f"{n_eval / wall:.2f} evaluations/s wall ({n_eval / cpu:.2f} per CPU-second), "
        f"validation RMSE q_f {ev['validation']['rmse_q_f_rad']:.4f} rad; {paper} "
        f"evaluations: ~{wall_p:.0f} s wall here, ~{cpu_p / cores:.0f} s on free cores "
        f"(goal < {goal:.0f} s: {'met' if max(wall_p, cpu_p / cores) < goal else 'NOT met'}); "
        f"kernel {ratio:.0f}x the readable framework"
    )
    return 0
