"""Training method M: the whole simulated annealing on the default dataset, with the
protocol's settings.

    impedance-lab bench train [--dataset DIR] [--protocol protocols/paper.toml]
                              [--evaluations N] [--step-ms MS] [--seed S] [--threads 2]
                              [--newton-tol-m M]
                              [--preset default|paper] [--start FILE|default|random]
                              [--readable-rows 50] [--out M.json]

Default dataset: ``synthesize_dataset(seed=0, profile="able")`` (the same as
``impedance-lab dataset synth --seed 0``) in a temporary folder. Settings: the
protocol's ``[training.m]`` (``training_settings``: budget, schedule, seed, start,
training step ``step_ms``); the options override them. ``--step-ms`` runs that step
AND the protocol's default step in the same run, the default first, and prints them
side by side.

Printed per step: the kernel's cost per evaluation at that step (1 and N threads, and
N threads at the annealing's looser Newton tolerance ``BE_TOL_TRAIN_M``; CPU ns per
simulated trial-ms: a 40 ms feature row is 40 ms of trial whatever the step), then
the whole training with its wall and CPU time, evaluations per second,
the validation RMSE of q_f at the model's 1 ms (what the live loop runs) and at the
training step. Once: the ratio against the readable framework
(``server.intent.simulate``) on a slice of ``--readable-rows`` feature rows of the
first training trial (the readable step runs at ~10^4 steps/s). Goal (issues 5, 16):
the paper's 5000 evaluations in under 60 s wall on a 2-core machine; a smaller
``--evaluations`` run is projected to 5000. Headline last.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path
from typing import Any

GOAL_S, PAPER_EVALUATIONS = 60.0, 5000


def _dataset(path: str | None) -> Path:
    if path:
        return Path(path)
    from server.participants import synthesize_dataset

    out = Path(tempfile.mkdtemp(prefix="bench_train_")) / "able0"
    synthesize_dataset(out, 0, "able")
    return out


def _settings(args: argparse.Namespace) -> Any:
    """MSettings from the protocol, with the command line's overrides."""
    from server.protocol import load_protocol
    from server.training import preset, start_option, training_settings

    proto = load_protocol(args.protocol)
    ms = training_settings(proto, args.threads)[0]
    anneal = ms.anneal if args.preset is None else preset(args.preset)
    upd: dict[str, Any] = {"max_evaluations": args.evaluations or ms.anneal.max_evaluations}
    upd["seed"] = ms.anneal.seed if args.seed is None else args.seed
    tol = ms.newton_tol_m if args.newton_tol_m is None else args.newton_tol_m
    start = ms.start
    if args.start is not None:
        upd["start"], start = start_option(args.start)
    settings = ms.model_copy(
        update={"anneal": anneal.model_copy(update=upd), "start": start, "restarts": args.restarts}
    )
    settings = type(settings).model_validate({**settings.model_dump(), "newton_tol_m": tol})
    return proto, settings


def _kernel_cost(settings: Any, space: Any, rows: Any, threads: int, step_ms: float) -> None:
    from server.intent import build_m_model
    from server.mtu import equations as eq
    from server.training import MObjective, start_coordinates, training_config

    model = build_m_model(training_config(settings.base, step_ms))
    x = start_coordinates(settings.start, space, settings.base) if settings.start else None
    x = space.from_p(model.p) if x is None else x
    trial_ms = rows.q_rad.shape[0] * 40.0
    runs = [(th, eq.BE_TOL_M, "") for th in sorted({1, threads})]
    runs.append((threads, eq.BE_TOL_TRAIN_M, " (the annealing's Newton tolerance)"))
    for th, tol, what in runs:
        with MObjective(model, rows, space, threads=th, newton_tol_m=tol) as f:
            f(x)  # compile or load the cache
            t1, c1 = time.perf_counter(), time.process_time()
            for _ in range(5):
                f(x)
            w_eval = (time.perf_counter() - t1) / 5
            cpu = (time.process_time() - c1) / 5
            steps = rows.q_rad.shape[0] * f.steps_per_row
        print(
            f"  cost at the start point, step {step_ms:g} ms, {th} thread(s){what}: "
            f"{w_eval * 1e3:7.1f} ms/evaluation wall, {cpu * 1e3:7.1f} ms CPU; "
            f"{cpu / trial_ms * 1e9:5.0f} ns CPU per simulated trial-ms "
            f"({cpu / steps * 1e9:4.0f} per {step_ms:g} ms step)"
        )


def _readable_ratio(settings: Any, rows: Any, n_rows: int, k: int) -> float:
    from server.intent import build_m_model, simulate
    from server.kernels import simulate_batch

    model = build_m_model(settings.base)
    e = rows.e[:n_rows]
    q0 = float(rows.q_rad[0])
    simulate_batch(model, e[:2], 40, q0_rad=q0)
    t1 = time.perf_counter()
    for _ in range(k):
        simulate_batch(model, e, 40, q0_rad=q0)
    t_kernel = (time.perf_counter() - t1) / k
    t1 = time.perf_counter()
    for _ in range(k):
        simulate(model, e, 40, q0_rad=q0)
    t_read = (time.perf_counter() - t1) / k
    n = e.shape[0] * 40
    print(
        f"readable vs kernel at 1 ms, {k} evaluations of {n} steps: readable "
        f"{t_read / n * 1e9:.0f} ns/step, kernel {t_kernel / n * 1e9:.0f} ns/step: ratio "
        f"{t_read / t_kernel:.0f}x; a readable evaluation of the training split would take "
        f"~{t_read / e.shape[0] * rows.q_rad.shape[0]:.0f} s"
    )
    return t_read / t_kernel


def _train(ds: Any, proto: Any, settings: Any, out: str | None) -> dict[str, Any]:
    from server.training import TextProgressBar, train_m, write_model

    t1, c1 = time.perf_counter(), time.process_time()
    doc = train_m(ds, proto.training.m.bounds, settings, progress=TextProgressBar())
    wall, cpu = time.perf_counter() - t1, time.process_time() - c1
    if out:
        write_model(doc, out)
        print(f"model: {out}")
    n_eval = doc["optimiser"]["evaluations"]
    ev = doc["evaluation"]
    at = ev.get("at_training_step", ev)
    best = doc["history"]["costs"]
    marks = [k for k in (250, 500, 1000, 2000, 3000) if k < len(best)]
    by = [f"{k}: {min(best[:k]):.4f}" for k in marks] + [f"{len(best)}: {min(best):.4f} rad"]
    print("  best training cost (at the training step) by evaluations: " + ", ".join(by))
    return {
        "step_ms": settings.step_ms,
        "evaluations": n_eval,
        "wall_s": wall,
        "cpu_s": cpu,
        "val_1ms": ev["validation"]["rmse_q_f_rad"],
        "val_step": at["validation"]["rmse_q_f_rad"],
        "train_1ms": ev["train"]["rmse_q_f_rad"],
        "load": os.getloadavg()[0],
    }


def _line(r: dict[str, Any], cores: int) -> str:
    n = r["evaluations"]
    wall_p, cpu_p = r["wall_s"] * PAPER_EVALUATIONS / n, r["cpu_s"] * PAPER_EVALUATIONS / n
    met = max(wall_p, cpu_p / cores) < GOAL_S
    return (
        f"step {r['step_ms']:g} ms: {n} evaluations in {r['wall_s']:.1f} s wall, "
        f"{r['cpu_s']:.1f} s CPU, {n / r['wall_s']:.1f} evaluations/s wall "
        f"({n / r['cpu_s']:.1f} per CPU-second); validation RMSE q_f at 1 ms "
        f"{r['val_1ms']:.4f} rad (at the training step {r['val_step']:.4f}); "
        f"{PAPER_EVALUATIONS} evaluations: ~{wall_p:.0f} s wall here, CPU / {cores} = "
        f"~{cpu_p / cores:.0f} s on {cores} free cores "
        f"(goal < {GOAL_S:.0f} s: {'met' if met else 'NOT met'}); "
        f"load after {r['load']:.1f}"
    )


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="impedance-lab bench train")
    ap.add_argument("--dataset", help="dataset folder (default: synthesise able, seed 0)")
    ap.add_argument("--protocol", default="protocols/paper.toml", help="[training.m] source")
    ap.add_argument("--evaluations", type=int, help="default: the protocol's max_evaluations")
    ap.add_argument(
        "--step-ms",
        type=float,
        help="an alternative training step [ms]; the protocol's step runs beside it",
    )
    ap.add_argument("--seed", type=int, help="annealing seed (default: the protocol's)")
    ap.add_argument(
        "--newton-tol-m",
        type=float,
        help="the annealing cost's Newton tolerance [m] (default the settings': 2e-9, exact;"
        " 6.3e-7: BE_TOL_TRAIN_M, ~12 %% less CPU, not exact)",
    )
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--restarts", type=int, default=1)
    ap.add_argument("--preset", help="annealing preset (default: the protocol's schedule)")
    ap.add_argument("--readable-rows", type=int, default=50)
    ap.add_argument("--readable-evaluations", type=int, default=20)
    ap.add_argument(
        "--start", help="a start file, an M model, 'default' or 'random' (default: protocol's)"
    )
    ap.add_argument("--out", help="also write the (last) trained model JSON here")
    args = ap.parse_args(argv)

    from server.training import load_dataset, m_rows, parameter_space

    t0 = time.perf_counter()
    proto, settings = _settings(args)
    folder = _dataset(args.dataset)
    tr = proto.training
    ds = load_dataset(folder, train_fraction=tr.train_fraction, split_seed=tr.split_seed)
    print(f"dataset {folder}: loaded in {time.perf_counter() - t0:.1f} s, sha256 {ds.sha256[:12]}")
    default_step = settings.step_ms
    steps = [default_step] + ([args.step_ms] if args.step_ms not in (None, default_step) else [])
    print(
        f"protocol {args.protocol}: {settings.anneal.max_evaluations} evaluations, seed "
        f"{settings.anneal.seed}, Newton tolerance of the annealing {settings.newton_tol_m:g} m, "
        f"training step {default_step:g} ms (default)"
        + (f" and {args.step_ms:g} ms (--step-ms)" if len(steps) > 1 else "")
        + f"; start: {'the start file' if settings.start else settings.anneal.start}"
    )
    space = parameter_space(tr.m.bounds, settings.base)
    rows = m_rows(ds, "train")
    n_rows = int(rows.q_rad.shape[0])
    print(
        f"training split: {len(rows.positions)} trials, {n_rows} feature rows, "
        f"{n_rows * 0.04:.1f} s simulated per evaluation = {n_rows * 40} steps of 1 ms"
    )
    cores = os.cpu_count() or 1
    print(f"cores visible: {cores}; load average {os.getloadavg()[0]:.2f}")
    ratio = _readable_ratio(settings, rows, args.readable_rows, args.readable_evaluations)
    results = []
    for step in steps:
        print(f"-- training step {step:g} ms{' (default)' if step == default_step else ''}")
        _kernel_cost(settings, space, rows, args.threads, step)
        s = settings.model_copy(update={"step_ms": step})
        results.append(_train(ds, proto, s, args.out))
        print("  " + _line(results[-1], cores))
    if len(results) > 1:
        a, b = results
        print(
            f"side by side: step {b['step_ms']:g} ms against the default {a['step_ms']:g} ms: "
            f"CPU x{b['cpu_s'] / a['cpu_s']:.2f}, wall x{b['wall_s'] / a['wall_s']:.2f}, "
            f"validation RMSE at 1 ms {b['val_1ms']:.4f} against {a['val_1ms']:.4f} rad "
            f"({(b['val_1ms'] / a['val_1ms'] - 1) * 100:+.1f} %)"
        )
    print(f"train M: {_line(results[0], cores)}; kernel {ratio:.0f}x the readable framework")
    return 0
