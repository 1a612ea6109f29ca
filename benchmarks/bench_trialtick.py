"""``impedance-lab bench trialtick``: the trial activity's CPU per engine tick.

Runs ``bench demo`` (the same participant, blocks and digest; its arguments are passed
on) with ``Trials.on_tick`` and the controllers' ``run_stretch`` timed by the loop
thread's CPU clock (``time.thread_time_ns``: the storage writer's thread is left out),
and prints per block kind (method, field or free space): the ticks, the activity's
CPU per tick, and of that the compiled stretch calls (the controller's steps, their
rows and the argument unboxing) and the rest (the trial loop's Python: plan, buffer,
task events, the feature windows). The two clocks cost about 0.3 µs per reading, so
the figures are a little above the uninstrumented ones; compare trees with this same
command.

    impedance-lab bench trialtick [--trials 12] [bench demo's other arguments]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

if str(Path(__file__).resolve().parent) not in sys.path:
    sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_demo

from server.intent import BController
from server.kernels import MController
from server.runtime import _act_trials

_clock = time.thread_time_ns


def main(argv: list[str]) -> int:
    if "--trials" not in argv:
        argv = ["--trials", "12", *argv]
    ticks: dict[tuple[str, bool], list[int]] = {}  # kind -> [ticks, on_tick ns, stretch ns]
    current: list[int] = [0, 0, 0]
    on_tick = _act_trials.Trials.on_tick
    stretches = {cls: cls.run_stretch for cls in (MController, BController)}

    def timed_on_tick(self: Any, ctx: Any) -> None:
        nonlocal current
        current = ticks.setdefault(
            (self.controller.method, self.field_vector is not None), [0, 0, 0]
        )
        t0 = _clock()
        on_tick(self, ctx)
        current[1] += _clock() - t0
        current[0] += 1

    def timed_stretch(inner: Any) -> Any:
        def run(*args: Any) -> Any:
            t0 = _clock()
            out = inner(*args)
            current[2] += _clock() - t0
            return out

        return run

    _act_trials.Trials.on_tick = timed_on_tick  # type: ignore[method-assign]
    for cls, inner in stretches.items():
        cls.run_stretch = timed_stretch(inner)  # type: ignore[method-assign]
    try:
        bench_demo.main(argv)
    finally:
        _act_trials.Trials.on_tick = on_tick  # type: ignore[method-assign]
        for cls, inner in stretches.items():
            cls.run_stretch = inner  # type: ignore[method-assign]
    print(f"{'trial activity':<20} {'ticks':>7} {'us/tick':>8} {'stretch':>8} {'rest':>8}")
    for (method, field), (n, ns, ns_stretch) in sorted(ticks.items()):
        kind = f"{method} {'force field' if field else 'free space'}"
        per, stretch = ns / max(n, 1) / 1e3, ns_stretch / max(n, 1) / 1e3
        print(f"{kind:<20} {n:7d} {per:8.1f} {stretch:8.1f} {per - stretch:8.1f}")
    return 0
