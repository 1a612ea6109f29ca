"""``impedance-lab bench demo``: the in-silico study's closed loop, one participant.

Runs one able-bodied virtual participant of the shipped demo (``DemoConfig``'s
defaults: ``protocols/paper.toml`` made into the study protocol) in this process,
with a small training budget so that the run is about the trials: dataset
synthesis, calibration and training are timed but not the figure. Each study block
(M and B, free space and force field) is timed on its own: simulated seconds (the
engine's ticks), wall seconds and CPU seconds of this process; the headline is the
simulated seconds per CPU second of each method's blocks (issue 15 asks >= 200 per
core). With ``--profile`` the blocks run under cProfile (figures inflated by it) and
the top cumulative entries inside the engine's tick are printed as shares.

The stored session's digest (every stream's samples and the trials) is printed so
that two runs (before and after a change) can be compared bit for bit.

    impedance-lab bench demo [--trials 4] [--timeout-s 10] [--seed 1] [--profile] [--top 25]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import shutil
import tempfile
import time
from hashlib import sha256
from pathlib import Path
from typing import Any

import server.demo._engine as demo_engine
from server.demo import DemoConfig, DemoPaths, participant_specs, run_participant
from server.demo._run import prepare_demo
from server.storage import SessionStore


class _BlockClock:
    """Attributes the engine's simulated seconds, wall and CPU to the current stage."""

    def __init__(self, profiler: cProfile.Profile | None) -> None:
        self.stage = "setup"
        self.rows: dict[str, list[float]] = {}  # stage -> [sim_s, wall_s, cpu_s]
        self.profiler = profiler

    def report(self, msg: dict[str, Any]) -> None:
        kind = msg.get("kind")
        if kind == "block":
            self.stage = str(msg["block"])
        elif kind == "stage":
            self.stage = str(msg["stage"])

    def wrap(self, run_until: Any) -> Any:
        clock = self

        def timed(he: Any, done: Any, max_s: float, chunk_s: float = 1.0) -> float:
            is_block = clock.stage.endswith(("free space", "force field"))
            prof = clock.profiler if is_block else None
            w0, c0 = time.perf_counter(), time.process_time()
            if prof is not None:
                prof.enable()
            try:
                sim_s = float(run_until(he, done, max_s, chunk_s))
            finally:
                if prof is not None:
                    prof.disable()
            row = clock.rows.setdefault(clock.stage, [0.0, 0.0, 0.0])
            row[0] += sim_s
            row[1] += time.perf_counter() - w0
            row[2] += time.process_time() - c0
            return sim_s

        return timed


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="impedance-lab bench demo", description=__doc__.split("\n")[0])
    p.add_argument("--trials", type=int, default=4, help="trials per block (multiple of 4)")
    p.add_argument("--timeout-s", type=float, default=10.0, help="trial timeout (paper: 30)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--profile", action="store_true", help="cProfile the blocks")
    p.add_argument("--top", type=int, default=25, help="profile entries printed")
    args = p.parse_args(argv)
    print(
        f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f};"
        f" {args.trials} trials per block, timeout {args.timeout_s} s, seed {args.seed}"
    )
    out = Path(tempfile.mkdtemp(prefix="bench_demo_"))
    cfg = DemoConfig(
        out=out,
        participants=1,
        amputee=False,
        seed=args.seed,
        trials_per_block=args.trials,
        evaluations=10,
        b_max_iter=10,
        task={"timeout_s": args.timeout_s},
        acquisition={"fe_repetitions": 2, "urd_repetitions": 1, "move_s": 3.0, "hold_s": 0.5},
        overrides={"calibration.contraction_s": 0.5, "calibration.rest_s": 0.5},
        workers=1,
        analyze=False,
    )
    profiler = cProfile.Profile() if args.profile else None
    clock = _BlockClock(profiler)
    original = demo_engine.HeadlessEngine.run_until
    demo_engine.HeadlessEngine.run_until = clock.wrap(original)  # type: ignore[method-assign]
    try:
        prepare_demo(cfg, DemoPaths(out))
        w0, c0 = time.perf_counter(), time.process_time()
        outcome = run_participant(participant_specs(cfg)[0], cfg, clock.report, threads=1)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        digest = session_digest(SessionStore.open(outcome.folder))
    finally:
        demo_engine.HeadlessEngine.run_until = original  # type: ignore[method-assign]
        shutil.rmtree(out, ignore_errors=True)
    print(f"participant: {outcome.trials} trials, {outcome.successes} successes;"
          f" {wall:.1f} s wall, {cpu:.1f} s CPU in all")  # fmt: skip
    print(f"stored session digest (streams, trials): {digest}")
    print(f"{'stage':<20} {'sim s':>8} {'wall s':>8} {'CPU s':>8} {'sim/wall':>9} {'sim/CPU':>8}")
    per_method: dict[str, list[float]] = {}
    for stage, (sim_s, wall_s, cpu_s) in clock.rows.items():
        print(f"{stage:<20} {sim_s:8.1f} {wall_s:8.1f} {cpu_s:8.1f}"
              f" {sim_s / wall_s:9.1f} {sim_s / max(cpu_s, 1e-9):8.1f}")  # fmt: skip
        if stage.endswith(("free space", "force field")):
            acc = per_method.setdefault(stage.split()[0], [0.0, 0.0, 0.0])
            for i, v in enumerate((sim_s, wall_s, cpu_s)):
                acc[i] += v
    if profiler is not None:
        _print_profile(profiler, args.top)
    tag = " (profiled: inflated)" if profiler is not None else ""
    print("headline" + tag + ": " + "; ".join(
        f"{m}: {s / w:.1f} sim s per wall s, {s / c:.1f} per CPU s"
        for m, (s, w, c) in sorted(per_method.items())
    ))  # fmt: skip
    return 0


def session_digest(store: SessionStore) -> str:
    """sha256 over every stream's samples and the trials' outcomes and measures: equal
    digests before and after an optimisation mean bit-identical stored results."""
    h = sha256()
    for name in sorted(store.streams):
        t_s, cols = store.read_stream(name)
        h.update(name.encode())
        h.update(t_s.tobytes())
        for key in sorted(cols):
            h.update(key.encode())
            h.update(cols[key].tobytes())
    for tr in store.trials():
        fields = (tr.block_index, tr.trial_index, tr.outcome, tr.start_t_s, tr.end_t_s)
        h.update(repr((fields, tr.method, tr.condition, tr.target_rad)).encode())
        h.update(repr(sorted(tr.measures.items())).encode())
    return h.hexdigest()[:16]


def _print_profile(profiler: cProfile.Profile, top: int) -> None:
    buf = io.StringIO()
    stats = pstats.Stats(profiler, stream=buf)
    total = max(
        (ct for (f, _, name), (_, _, _, ct, _) in stats.stats.items() if name == "_tick"),  # type: ignore[attr-defined]
        default=0.0,
    )
    print(f"profile of the blocks: cumulative seconds inside Engine._tick: {total:.1f}")
    rows = sorted(stats.stats.items(), key=lambda kv: -kv[1][3])  # type: ignore[attr-defined]
    for (path, line, name), (_, ncalls, tt, ct, _) in rows[:top]:
        where = f"{Path(path).parent.name}/{Path(path).name}:{line}" if line else path
        share = 100.0 * ct / total if total else 0.0
        print(f"  {share:5.1f} %  {ct:7.2f} s cum {tt:6.2f} s own {ncalls:8d} calls", name, where)


if __name__ == "__main__":
    raise SystemExit(main([]))
