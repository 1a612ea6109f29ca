"""``impedance-lab bench loop``: the live loop during a running reaching block.

For each observer count (default 1 and 20, one of the 20 stuck: it stops reading
its socket) the benchmark runs the real engine on the real clock
(``MonotonicClock``) with the synthetic EMG source and the method-M step of
``server.intent`` (the readable core, 4 steps of 1 ms per 4 ms tick), inside the
real web app (``server.api.create_app`` on uvicorn, an ephemeral loopback port),
and connects websocket observers with observer-link tokens from a *separate
process* (as browsers would be: their decoding does not share our GIL).

Reported: tick compute p50/p99, deadline lateness (jitter) p50/p99/max, missed
deadlines and overruns, and the latency from an EMG sample's arrival (the loop's
``read()`` that delivered it) to the websocket frame that reflects it, as received
by the observers (p50/p99; same CLOCK_MONOTONIC in both processes). Without
``server.api`` (or with ``--no-ws``) the latency is measured up to the publisher.

Both engine modes of ``serve`` are measured in one run (``--engine process,inline``),
each as ``serve`` sets it up: real-time priority 10 for the loop (``--realtime-priority
0``: normal scheduling), and in process mode the engine process pinned to the last CPU
(``--pin both``: the web server, this process, on the others; ``none``: nothing). Each mode
gets its verdict against the budgets (DESIGN §5): tick compute p99 < 1 ms, jitter p99
< 2 ms, no missed deadline with 20 observers. The exit status is that of the default
mode (process).

    impedance-lab bench loop [--seconds 60] [--observers 1,20] [--engine process,inline]
                             [--realtime-priority 10] [--pin engine] [--no-ws] [--tick-hz 250]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

# The helpers below and the engine process (spawn) import the _loop_* modules by name.
if str(Path(__file__).resolve().parent) not in sys.path:
    sys.path.insert(0, str(Path(__file__).resolve().parent))

from _loop_report import print_run, print_side_by_side, print_verdict
from _loop_runs import run_publisher_only, run_websockets


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="impedance-lab bench loop", description=__doc__.split("\n")[0])
    p.add_argument("--seconds", type=float, default=60.0, help="measured seconds per run")
    p.add_argument("--observers", default="1,20", help="observer counts, comma-separated")
    p.add_argument("--no-ws", action="store_true", help="measure up to the publisher only")
    p.add_argument("--tick-hz", type=float, default=250.0)
    p.add_argument(
        "--engine",
        default="process,inline",
        help="engine modes to measure, comma-separated (process: its own process, the"
        " default of serve; inline: in the web server's process)",
    )
    p.add_argument(
        "--realtime-priority",
        type=int,
        default=10,
        help="SCHED_FIFO priority of the loop, as serve's default (0: normal scheduling)",
    )
    p.add_argument(
        "--pin",
        choices=("engine", "both", "none"),
        default="engine",
        help="process mode: the engine process on the last CPU (engine, as serve), and the"
        " web server on the others (both), or nothing pinned (none)",
    )
    p.add_argument("--in-process", action="store_true", help="the same as --engine inline")
    args = p.parse_args(argv)
    if args.seconds <= 0:
        raise ValueError("--seconds: must be > 0")
    modes = ["inline"] if args.in_process else [m.strip() for m in args.engine.split(",")]
    for m in modes:
        if m not in ("process", "inline"):
            raise ValueError(f"--engine: {m!r} is not process or inline")
    rt = args.realtime_priority if args.realtime_priority > 0 else None
    counts = [int(x) for x in args.observers.split(",") if x.strip()]
    print(
        f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f};"
        f" engines: {', '.join(modes)}; loop priority {rt or 'normal'};"
        f" pinning (process mode): {args.pin}"
    )
    try:
        import server.api

        have_api = hasattr(server.api, "create_app")
    except ImportError:
        have_api = False
    by_mode: dict[str, list[dict]] = {}
    for mode in modes:
        child, pin = mode == "process", args.pin
        results = by_mode[mode] = []
        if args.no_ws or not have_api:
            if not have_api:
                print("server.api.create_app not available: latency measured up to the publisher")
            r = run_publisher_only(args.seconds, args.tick_hz, rt, child, pin)
            print_run(r, args.seconds)
            results.append(r)
        else:
            for n in counts:
                stuck = 1 if n >= 20 else 0
                r = run_websockets(args.seconds, n, stuck, args.tick_hz, rt, child, pin)
                print_run(r, args.seconds)
                results.append(r)
    verdicts = {mode: print_verdict(mode, results) for mode, results in by_mode.items()}
    print_side_by_side(by_mode)
    return 0 if verdicts.get("process", next(iter(verdicts.values()))) else 1


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--observer-client":  # as before the split
        from _loop_observers import client_main

        raise SystemExit(client_main(sys.argv[2]))
    raise SystemExit(main(sys.argv[1:]))
