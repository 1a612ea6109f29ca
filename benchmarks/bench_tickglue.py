"""``impedance-lab bench tickglue``: the engine's own per-tick work, without the stages.

Runs ``LoopRunner.run`` -> an ``Engine._tick``-like locked call -> ``Ticker.tick`` on
a ``FakeClock`` at the demo's 62.5 Hz (16 steps of 1 ms per tick), with stand-ins for
the session, the front end (a feature row every other tick) and the activity that do
next to nothing. What remains is the glue the engine adds to every tick: the loop's
deadline, clock and statistics, the ticker's step times, its context and its frame
schedule (publish rate 1 Hz, as the headless engine's config). Prints CPU µs per tick
(``time.process_time``), the minimum and the median over repeats; the minimum is the
figure to compare (a loaded machine only adds time).

    impedance-lab bench tickglue [--ticks 20000] [--repeats 7]
"""

from __future__ import annotations

import argparse
import os
import threading
import time
from typing import Any

import numpy as np

from server.runtime._activity import BLANK_SCREEN, Screen
from server.runtime._clock import FakeClock
from server.runtime._frontend import FrontEndOutput
from server.runtime._loop import LoopRunner, TickInfo
from server.runtime._ticker import Ticker

N_CHANNELS = 4
_ROW, _ROW_T = np.zeros((1, N_CHANNELS)), np.zeros(1)
_NO_ROWS, _NO_T = np.zeros((0, N_CHANNELS)), np.zeros(0)


class _Faults:
    def record(self, kind: str, t_s: float, detail: str) -> None:
        raise AssertionError(f"{kind} at {t_s}: {detail}")


class _FrontEnd:
    """Poll: a feature row every other tick (the demo has one per 40 ms of 16 ms ticks)."""

    class watchdog:  # noqa: N801 (the front end's attribute of that name)
        stalled = False

    class source:  # noqa: N801
        class state:  # noqa: N801
            value = "streaming"

    latest_rms = np.zeros(N_CHANNELS)
    last_sample_t_s = 0.0
    arrival_s = 0.0

    def __init__(self) -> None:
        self.polls = 0

    def poll(self, now_s: float) -> FrontEndOutput:
        self.polls += 1
        if self.polls % 2:
            return FrontEndOutput(32, _ROW, _ROW_T, now_s, now_s, None)
        return FrontEndOutput(32, _NO_ROWS, _NO_T, now_s, now_s, None)


class _Session:
    def __init__(self) -> None:
        self.clock_t0_s = self.t_offset_s = self.t_sim_s = 0.0
        self.last_tick_compute_s = 0.0
        self.faults = _Faults()
        self.frontend = _FrontEnd()
        self.screen: Screen = BLANK_SCREEN
        self.session_id = "bench"
        self._next_flush_s = -1.0

    def time(self, t_loop_s: float) -> float:
        return t_loop_s - self.clock_t0_s + self.t_offset_s

    def normalize(self, rows: np.ndarray, normalizer: Any) -> np.ndarray:
        return rows

    def store_features(self, t_s: np.ndarray, raw: np.ndarray, norm: Any) -> None:
        pass

    def maybe_flush(self, t_s: float) -> None:
        if t_s >= self._next_flush_s:
            self._next_flush_s = t_s + 0.5


class _Runner:
    phase = "block"
    activity = None

    def __init__(self) -> None:
        self.session = _Session()

    def normalizer(self) -> None:
        return None

    def on_tick(self, ctx: Any) -> None:
        pass

    def screen(self) -> Screen:
        return BLANK_SCREEN

    def frame(self, t_s: float) -> dict[str, Any]:
        return {}


def _loop() -> LoopRunner:
    clock = FakeClock()
    ticker = Ticker(
        step_s=1e-3, steps_per_tick=16, max_catchup_ticks=6, publish_hz=1.0, scene_hz=1.0,
        offer_state=lambda topic, frame: None, offer_scene=None,
    )  # fmt: skip
    runner: Any = _Runner()
    lock = threading.RLock()

    def tick(info: TickInfo) -> None:  # Engine._tick's body
        with lock:
            ticker.tick(runner, info)
            runner.session.last_tick_compute_s = clock.now() - info.now_s

    return LoopRunner(62.5, tick, clock)


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(
        prog="impedance-lab bench tickglue", description=__doc__.split("\n")[0]
    )
    p.add_argument("--ticks", type=int, default=20_000)
    p.add_argument("--repeats", type=int, default=7)
    args = p.parse_args(argv)
    per_tick_us = []
    for _ in range(args.repeats):
        loop = _loop()
        c0 = time.process_time()
        loop.run(args.ticks)
        per_tick_us.append((time.process_time() - c0) / args.ticks * 1e6)
        assert loop.tick_errors == 0
    per_tick_us.sort()
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f};"
          f" {args.ticks} ticks x {args.repeats}")  # fmt: skip
    print(f"engine glue per tick: min {per_tick_us[0]:.2f} µs CPU,"
          f" median {per_tick_us[len(per_tick_us) // 2]:.2f} µs")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main([]))
