"""The printed figures of one ``bench loop`` run."""

from __future__ import annotations

from typing import Any

import numpy as np
from _loop_engine import WARMUP_S


def print_run(r: dict[str, Any], seconds: float) -> None:
    lat = r["latency"] * 1e3
    frames = r["frames"]
    live = [f for i, f in enumerate(frames) if i >= r.get("stuck", 0)]
    print(
        f"-- {r['observers']} observer(s)"
        + (f", {r['stuck']} stuck" if r.get("stuck") else "")
        + f" ({r['where']}, engine {r.get('engine', '?')}), {seconds:g} s, {r['ticks']} ticks"
    )
    print(
        f"   tick compute  p50 {r['compute_p50_ms']:.3f} ms  p99 {r['compute_p99_ms']:.3f} ms"
        f"  max {r['compute_max_ms']:.2f} ms"
    )
    print(
        f"   lateness      p50 {r['lateness_p50_ms']:.3f} ms  p99 {r['lateness_p99_ms']:.3f} ms"
        f"  max {r['lateness_max_ms']:.2f} ms"
    )
    print(
        f"   missed deadlines {r['missed']}  overruns {r['overruns']}"
        f"  tick errors {r['tick_errors']}  scheduling: {r['realtime'] or 'normal'}"
    )
    if r["slow_ticks"]:
        print(f"   latest ticks > 1 ms (front end/activity/publish): {', '.join(r['slow_ticks'])}")
    if r["misses"]:
        print(f"   latest missed deadlines (time before the end): {', '.join(r['misses'])}")
    print(
        f"   EMG reader thread (source read + quality + features, every 5 ms):"
        f" p50 {r['reader_p50_ms']:.3f} ms  p99 {r['reader_p99_ms']:.3f} ms"
    )
    if lat.size:
        print(
            f"   EMG arrival -> {r['where']} frame: p50 {np.percentile(lat, 50):.1f} ms"
            f"  p99 {np.percentile(lat, 99):.1f} ms  max {lat.max():.1f} ms (n={lat.size})"
        )
    if live:
        print(
            f"   frames per live client: min {min(live)} max {max(live)}"
            f" (~{min(live) / r.get('span_s', seconds + WARMUP_S):.1f} Hz)"
        )
    print(f"   gc pauses {r['gc']}")
    print(
        f"   publish pump {r['publish']}  faults {r['faults']}"
        + (f"  hub {r['hub']}" if "hub" in r else "")
    )


def verdict(results: list[dict[str, Any]]) -> tuple[bool, float, float, int, int]:
    """DESIGN §5 on one mode's runs: (pass, worst compute p99 ms, worst jitter p99 ms,
    missed deadlines in the runs with the most observers, that observer count)."""
    worst_compute = max(r["compute_p99_ms"] for r in results)
    worst_jitter = max(r["lateness_p99_ms"] for r in results)
    most = max(r["observers"] for r in results)
    missed = sum(r["missed"] for r in results if r["observers"] == most)
    ok = worst_compute < 1.0 and worst_jitter < 2.0 and missed == 0 and most >= 20
    return ok, worst_compute, worst_jitter, missed, most


def print_verdict(mode: str, results: list[dict[str, Any]]) -> bool:
    ok, compute, jitter, missed, most = verdict(results)
    print(
        f"budget, engine {mode}: tick compute p99 {compute:.3f} ms (< 1 ms), jitter p99"
        f" {jitter:.3f} ms (< 2 ms), missed deadlines with {most} observers {missed} (= 0,"
        f" with 20 observers): {'PASS' if ok else 'FAIL'}"
    )
    return ok


def print_side_by_side(by_mode: dict[str, list[dict[str, Any]]]) -> None:
    """One markdown row per run, for benchmarks/RESULTS.md."""
    print(
        "\n| engine | observers | tick compute p50 / p99 | lateness p99 / max | missed |"
        " EMG -> frame p50 / p99 | scheduling |"
    )
    print("|---|---|---|---|---|---|---|")
    for mode, results in by_mode.items():
        for r in results:
            lat = r["latency"] * 1e3
            emg = (
                f"{np.percentile(lat, 50):.1f} / {np.percentile(lat, 99):.1f} ms"
                if lat.size
                else "—"
            )
            obs = f"{r['observers']}" + (f" ({r['stuck']} stuck)" if r.get("stuck") else "")
            cpus = f", CPU {r['engine_cpus']}" if r.get("engine_cpus") else ""
            print(
                f"| {mode} | {obs} | {r['compute_p50_ms']:.2f} / {r['compute_p99_ms']:.2f} ms |"
                f" {r['lateness_p99_ms']:.2f} / {r['lateness_max_ms']:.1f} ms | {r['missed']} |"
                f" {emg} | {r['realtime'] or 'normal'}{cpus} |"
            )
