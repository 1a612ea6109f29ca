"""Framework step costs: latency of one trial, throughput of the training's batched use.

    impedance-lab bench kernel [--seconds 60] [--readable-seconds 6] [--trials 18]
                               [--trial-seconds 8] [--steps-ms 1,4,5,8,10]

- latency: ``simulate_batch`` on one 60 s input at 1 kHz, ns per step (best of
  ``--repeat`` runs after compilation), against the readable ``simulate`` on a prefix;
- throughput: the training cost of ``--trials`` trials of ``--trial-seconds`` each (the
  bench input at different phases, the size of the default training split), ns per
  trial-step: the sequential kernel (``cost_batch``, one trial after the other) on one
  thread, and split into 2 groups on 2 threads (as ``MObjective`` does). Wall and CPU
  (process) time are printed: on a shared machine the CPU time is the fairer figure.
  These figures are per 1 ms step: a trial-step is a trial-ms;
- throughput at the training steps ``--steps-ms`` (``[training.m] step_ms``, the
  framework of ``server.training.training_config``): the same 2-group use, in ns per
  simulated trial-ms (what a training evaluation costs per ms of recorded trial) and
  per step of that size, against 1 ms, and per step with the annealing's looser Newton
  tolerance (``BE_TOL_TRAIN_M``). A coarser step changes the answer (docs/kernels.md);
  The candidates tried and rejected for the training (lock-step trials, ``prange``,
  fastmath) and their figures are in docs/kernels.md.
  Goals (issues 2 and 16): ratio >= 100x, <= 300 ns per trial-step.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def _input(seconds: float) -> np.ndarray:
    t = np.arange(0.0, seconds, 0.04)
    c = 0.4 + 0.2 * np.sin(2 * np.pi * 0.05 * t)
    d = 0.015 * np.sin(2 * np.pi * 0.2 * t)
    return np.column_stack([c - d, c + d])


def _trials(n: int, seconds: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n trials of the bench input, each starting at another phase; target = 0.2 sin."""
    rows = int(seconds / 0.04)
    full = _input(n * seconds + 60.0)
    e, q = [], []
    for k in range(n):
        off = int(k * 60.0 / 0.04 / max(n, 1)) % max(full.shape[0] - rows, 1)
        e.append(full[off : off + rows])
        q.append(0.2 * np.sin(np.arange(rows) * 0.04 + k))
    start = np.arange(n + 1, dtype=np.int64) * rows
    return np.ascontiguousarray(np.vstack(e)), np.concatenate(q), start


def _best(fn, repeat: int) -> tuple[float, float]:
    """(best wall, best CPU) seconds of fn() over ``repeat`` runs."""
    bw = bc = float("inf")
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        bw = min(bw, time.perf_counter() - t0)
        bc = min(bc, time.process_time() - c0)
    return bw, bc


def _steps_table(args, model, groups, pool, trial_ms: int) -> dict[float, float]:
    """The 2-group cost at each training step: ns per simulated trial-ms and per step;
    returns {step_ms: wall ns per simulated trial-ms}."""
    from server.intent import build_m_model
    from server.kernels import cost_batch, steps_per_feature_row
    from server.mtu import equations as eq
    from server.training import training_config

    print(f"throughput at the training steps (2 groups on 2 threads, {trial_ms} trial-ms):")
    ref = None
    out = {}
    for step in (float(v) for v in args.steps_ms.split(",")):
        m = model if step == 1.0 else build_m_model(training_config(model.config, step))
        spr = steps_per_feature_row(m)

        def fn(m=m, tol=eq.BE_TOL_M):
            return list(
                pool.map(lambda g: cost_batch(m, g[0], g[1], g[2], None, None, tol), groups)
            )

        fn()
        w, c = _best(fn, max(2, args.repeat // 2))
        # the annealing's own cost: Newton stops at BE_TOL_TRAIN_M (server.mtu._implicit)
        _, c_t = _best(lambda: fn(tol=eq.BE_TOL_TRAIN_M), max(2, args.repeat // 2))
        ref = ref or c
        n_steps = trial_ms * spr // 40
        print(
            f"  step {step:4g} ms ({spr:2d} per 40 ms row): {w / trial_ms * 1e9:7.1f} ns wall, "
            f"{c / trial_ms * 1e9:7.1f} ns CPU per simulated trial-ms; "
            f"{c / n_steps * 1e9:6.0f} ns CPU per step; CPU x{ref / c:4.1f} against 1 ms; "
            f"training's Newton tolerance {c_t / n_steps * 1e9:4.0f} ns CPU per step "
            f"(x{c / c_t:4.2f})"
        )
        out[step] = w / trial_ms * 1e9
    return out


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="impedance-lab bench kernel")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--readable-seconds", type=float, default=6.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--trials", type=int, default=18)
    ap.add_argument("--trial-seconds", type=float, default=8.0)
    ap.add_argument("--steps-ms", default="1,4,5,8,10", help="training steps to compare [ms]")
    ap.add_argument("--protocol", default="protocols/paper.toml", help="its [training.m] step_ms")
    args = ap.parse_args(argv)

    import os
    from concurrent.futures import ThreadPoolExecutor

    from server.intent import build_m_model, simulate
    from server.kernels import cost_batch, simulate_batch

    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    model = build_m_model()
    e = _input(args.seconds)
    n = e.shape[0] * 40
    t0 = time.perf_counter()
    simulate_batch(model, e[:2], 40)  # compile (or load the cache)
    print(f"kernel compile/load: {time.perf_counter() - t0:.2f} s")
    wall, cpu = _best(lambda: simulate_batch(model, e, 40), args.repeat)
    k_ns = wall / n * 1e9
    er = e[: int(args.readable_seconds / 0.04)]
    t0 = time.perf_counter()
    simulate(model, er, 40)
    r_ns = (time.perf_counter() - t0) / (er.shape[0] * 40) * 1e9
    print(f"input: {args.seconds:.0f} s at 1 kHz = {n} steps")
    print(
        f"latency, one trial (simulate_batch): {k_ns:8.1f} ns/step wall, "
        f"{cpu / n * 1e9:8.1f} ns/step CPU, best of {args.repeat}"
    )
    print(f"readable: {r_ns:10.1f} ns/step ({er.shape[0] * 40} steps)")
    print(f"latency ratio readable/kernel: {r_ns / k_ns:.0f}x")

    eb, qb, st = _trials(args.trials, args.trial_seconds)
    steps = eb.shape[0] * 40  # trial-steps
    half = args.trials // 2
    groups = [(eb[: st[half]], qb[: st[half]], st[: half + 1]),
              (eb[st[half]:], qb[st[half]:], st[half:] - st[half])]  # fmt: skip
    print(
        f"throughput: {args.trials} trials x {args.trial_seconds:.0f} s = {steps} "
        "trial-steps per evaluation"
    )
    pool = ThreadPoolExecutor(2)
    cands = {
        "sequential (cost_batch), 1 thread": lambda: cost_batch(model, eb, qb, st, 40),
        "sequential, 2 groups on 2 threads": lambda: list(
            pool.map(lambda g: cost_batch(model, g[0], g[1], g[2], 40), groups)
        ),
    }
    base = None
    best_ns = float("inf")
    for name, fn in cands.items():
        w, c = _best(fn, max(2, args.repeat // 2))
        ns_w, ns_c = w / steps * 1e9, c / steps * 1e9
        base = base or ns_w
        best_ns = min(best_ns, ns_w)
        print(
            f"  {name:48s} {ns_w:8.1f} ns/trial-step wall, {ns_c:8.1f} CPU, "
            f"{w * 1e3:7.1f} ms/evaluation, {base / ns_w:4.1f}x"
        )
    by_step = _steps_table(args, model, groups, pool, steps)
    pool.shutdown()
    ok = r_ns / k_ns >= 100 and best_ns <= 300
    print(
        f"ratio readable/kernel: {r_ns / k_ns:.0f}x latency, {r_ns / best_ns:.0f}x "
        f"throughput; best {best_ns:.0f} ns per trial-step wall at 1 ms "
        f"(goal >= 100x and <= 300 ns per trial-step: {'met' if ok else 'NOT met'})"
    )
    from server.protocol import load_protocol

    default = load_protocol(args.protocol).training.m.step_ms
    if default in by_step:
        ns = by_step[default]
        print(
            f"at the protocol's training step {default:g} ms ({args.protocol}): {ns:.0f} ns "
            f"wall per simulated trial-ms (<= 300: {'met' if ns <= 300 else 'NOT met'}; "
            "a coarser step, not the same arithmetic: docs/kernels.md)"
        )
    return 0
