"""CPU cost of the closed loop's front end per engine tick, and a digest of its output.

A virtual participant (able, keeps_low, seed 1) reaches for targets that change every
3 s while its cursor follows a slow sine; every 16 ms tick (the engine's, 62.5 Hz)
the runtime's ``EmgFrontEnd.poll`` reads it (body, motion capture, EMG synthesis),
cleans the samples and streams the RMS features, and the rows are normalised as the
session does. Printed per tick, in µs of process CPU (min over ``--repeat`` runs):

- ``read``: the participant's ``read()`` alone (its ticks and its EMG);
- ``fused``: its ``read_features``, the read and the features' live step in one
  compiled call, with the rows taken (what the front end's fused read is built on);
- ``poll``: the whole front end of a tick, plus the normalisation of its rows.

The digest covers every raw sample and time, every feature row, time and normalised
row, and the measured wrist angle after each tick: a change meant to be exact must
keep it. The last line is the headline.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import os
import time
import warnings
from collections.abc import Callable
from typing import Any

TICK_S = 0.016


def _setup(seed: int) -> tuple[Any, Any, Any, list[float]]:
    from server.features import Normalizer
    from server.participants import (
        ScreenView,
        VirtualParticipantSource,
        get_profile,
        make_individual,
    )
    from server.runtime._config import EngineConfig
    from server.runtime._frontend import EmgFrontEnd

    clock = [0.0]

    def screen() -> ScreenView:
        t = clock[0]
        target = 0.35 if int(t / 3.0) % 2 == 0 else -0.2
        return ScreenView(cursor_rad=0.05 + 0.1 * math.sin(t), target_rad=target)

    ind = make_individual(get_profile("able"), seed)
    src = VirtualParticipantSource(ind, screen, clock=lambda: clock[0])
    src.start()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the 20-500 Hz band clamped at 200 Hz
        fe = EmgFrontEnd(
            src,
            EngineConfig().feature_config(src.fs_hz),
            on_raw=lambda t, x: None,
            on_connection=lambda ev: None,
        )
    norm = Normalizer(max_per_channel=(30.0,) * src.n_channels, floor=0.005)
    return src, fe, norm, clock


def _run(seed: int, sim_s: float, what: str, digest: hashlib._Hash | None = None) -> float:
    src, fe, norm, clock = _setup(seed)
    if digest is not None:
        fe._on_raw = lambda t, x: (digest.update(t.tobytes()), digest.update(x.tobytes()))
    n_ticks = round(sim_s / TICK_S)
    step: Callable[[float], None]
    if what == "read":

        def step(now: float) -> None:
            src.read()

    elif what == "fused":
        pipe = fe._pipeline

        def step(now: float) -> None:
            with pipe.lock:
                _, _, k = src.read_features(pipe.fast_args)
                if k > 0:
                    pipe.rows_of(k)

    else:

        def step(now: float) -> None:
            out = fe.poll(now)
            if out.rows.shape[0]:
                rn = norm.apply(out.rows)
                if digest is not None:
                    digest.update(out.rows.tobytes())
                    digest.update(out.row_t_s.tobytes())
                    digest.update(rn.tobytes())
            if digest is not None:
                digest.update(repr(fe.measured_angle).encode())

    for k in range(50):  # warm: compiled kernels loaded, first blocks drawn
        clock[0] = (k + 1) * TICK_S
        step(clock[0])
    c0 = time.process_time()
    for k in range(50, 50 + n_ticks):
        clock[0] = (k + 1) * TICK_S
        step(clock[0])
    return (time.process_time() - c0) / n_ticks * 1e6


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="impedance-lab bench frontend", description=__doc__)
    ap.add_argument("--sim-s", type=float, default=60.0, help="simulated seconds per run")
    ap.add_argument("--repeat", type=int, default=3, help="runs per figure (min is kept)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    load = os.getloadavg()[0]
    print(f"machine: {os.cpu_count()} CPUs, load average {load:.2f}; ticks of {TICK_S * 1e3:g} ms")
    h = hashlib.sha256()
    _run(args.seed, args.sim_s, "poll", h)
    print(f"front end digest (raw, rows, times, normalised, angle): {h.hexdigest()[:16]}")
    read_us = min(_run(args.seed, args.sim_s, "read") for _ in range(args.repeat))
    fused_us = min(_run(args.seed, args.sim_s, "fused") for _ in range(args.repeat))
    poll_us = min(_run(args.seed, args.sim_s, "poll") for _ in range(args.repeat))
    print(f"participant read: {read_us:.1f} µs CPU per tick")
    print(f"participant read + features, one compiled call: {fused_us:.1f} µs CPU per tick")
    print(f"front end (poll + normalise): {poll_us:.1f} µs CPU per tick")
    print(f"headline: front end {poll_us:.1f} µs CPU per {TICK_S * 1e3:g} ms tick")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
