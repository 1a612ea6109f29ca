"""``impedance-lab bench handoff``: what handing samples and rows to storage costs a tick.

Drives a real ``LiveSession`` (real ``SessionStore`` and ``SessionWriter``) with the
data the in-silico trials give it per 16 ms engine tick: 16 ``state`` rows written as
a block (``reserve``/``commit``, as the trial stretches do), 3-4 raw EMG samples of 8
channels (200 Hz), a raw and a normalised feature row every 40 ms, ``maybe_flush``
at the end of the tick, and an event every 4 s (a durable commit). Between ticks the
loop thread busy-waits ``--tick-us`` of wall time, holding the GIL as the engine's
Python does, so that the writer thread sees the demo's pace (about 60x real time).

Reports, per tick and per simulated second: the loop thread's CPU inside the hand-off
calls (``thread_time``), and the writer thread's CPU (``SessionWriter.stats().cpu_s``),
which a profile of the loop's thread does not show. Reads the stored streams back and
checks their row counts.

    impedance-lab bench handoff [--sim-s 120] [--tick-us 250] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from server.runtime._faults import FaultLog
from server.runtime._session import LiveSession
from server.runtime._streams import session_streams
from server.storage import DataRoot

TICK_MS, EMG_HZ, FEAT_MS, EVENT_EVERY_MS = 16, 200, 40, 4000


def _run(root: DataRoot, sid: str, sim_s: float, tick_us: float) -> dict[str, float]:
    store = root.create_session(sid, "B01", streams=session_streams(8, float(EMG_HZ)))
    writer = store.writer()
    s = LiveSession(
        store,
        writer,
        SimpleNamespace(name="bench"),  # type: ignore[arg-type]
        SimpleNamespace(),  # type: ignore[arg-type]
        clock_t0_s=0.0,
        t_offset_s=0.0,
        publish=lambda topic, payload: None,
        faults=FaultLog(report=lambda ev: None),
        n_channels=8,
    )
    rng = np.random.default_rng(0)
    block = rng.standard_normal((TICK_MS, len(s.state_rows.columns)))
    emg_pool = rng.integers(-128, 128, (64, 4, 8)).astype(np.float64)
    feat = rng.random((1, 8))
    n_ticks = int(sim_s * 1000) // TICK_MS
    emg_next = 0  # index of the next EMG sample (200 Hz)
    feat_next_ms = FEAT_MS
    cpu = 0.0
    for k in range(n_ticks):
        spin_until = time.perf_counter() + tick_us * 1e-6
        t_end_ms = (k + 1) * TICK_MS
        t_rows = np.arange(k * TICK_MS + 1, t_end_ms + 1) * 1e-3  # made outside the timing
        emg_last = t_end_ms * EMG_HZ // 1000
        t_emg = np.arange(emg_next + 1, emg_last + 1) / EMG_HZ
        emg = emg_pool[k % 64, : emg_last - emg_next].copy()
        feat_due = t_end_ms >= feat_next_ms
        feat_raw, feat_norm = feat.copy(), feat * 0.5
        t_feat = np.array([feat_next_ms * 1e-3])
        t = t_end_ms * 1e-3
        if t_end_ms % EVENT_EVERY_MS < TICK_MS:
            s.emit("bench_event", t, {"k": k}, publish=False)
        c0 = time.thread_time()
        done = 0
        while done < TICK_MS:
            t_blk, rows = s.state_rows.reserve(TICK_MS - done)
            m = len(rows)
            rows[:] = block[done : done + m]
            t_blk[:] = t_rows[done : done + m]
            s.state_rows.commit(m)
            done += m
        if t_emg.shape[0]:
            s.store_raw(t_emg, emg)
            emg_next = emg_last
        if feat_due:
            s.store_features(t_feat, feat_raw, feat_norm)
            feat_next_ms += FEAT_MS
        s.maybe_flush(t)
        cpu += time.thread_time() - c0
        while time.perf_counter() < spin_until:
            pass
    s.flush_rows()
    writer.close()
    st = writer.stats()
    t_s, _ = store.read_stream("state")
    emg_t, _ = store.read_stream("emg")
    if t_s.shape[0] != n_ticks * TICK_MS or emg_t.shape[0] != emg_next:
        raise RuntimeError(f"stored {t_s.shape[0]} state rows and {emg_t.shape[0]} EMG samples")
    sim = n_ticks * TICK_MS * 1e-3
    return {"ticks": n_ticks, "sim_s": sim, "loop_cpu_s": cpu, "writer_cpu_s": st.cpu_s,
            "commits": st.commits, "dropped": st.dropped_batches}  # fmt: skip


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(
        prog="impedance-lab bench handoff", description=__doc__.split("\n")[0]
    )
    p.add_argument("--sim-s", type=float, default=120.0, help="simulated seconds per run")
    p.add_argument("--tick-us", type=float, default=250.0, help="wall time per tick [us]")
    p.add_argument("--repeat", type=int, default=3, help="runs (the best is the headline)")
    args = p.parse_args(argv)
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f};"
          f" {args.sim_s:g} sim s per run, {args.tick_us:g} us per {TICK_MS} ms tick")  # fmt: skip
    work = Path(tempfile.mkdtemp(prefix="bench_handoff_"))
    best: dict[str, Any] | None = None
    try:
        root = DataRoot(work / "sessions")
        root.add_participant("B01")
        for i in range(args.repeat):
            r = _run(root, f"handoff{i}", args.sim_s, args.tick_us)
            loop_us, writer_us = (1e6 * r[k] / r["ticks"] for k in ("loop_cpu_s", "writer_cpu_s"))
            print(f"run {i}: loop thread {loop_us:6.1f} us/tick, writer thread {writer_us:6.1f}"
                  f" us/tick; {r['commits']} commits, {r['dropped']} batches dropped")  # fmt: skip
            if best is None or loop_us + writer_us < best["total_us"]:
                best = {"loop_us": loop_us, "writer_us": writer_us, "total_us": loop_us + writer_us}
    finally:
        shutil.rmtree(work, ignore_errors=True)
    assert best is not None
    per_s = 1000 / TICK_MS / 1000  # ms of CPU per sim s from us per tick
    print(f"headline: storage hand-off {best['total_us']:.1f} us of CPU per {TICK_MS} ms tick"
          f" (loop {best['loop_us']:.1f} + writer {best['writer_us']:.1f}),"
          f" {best['total_us'] * per_s:.2f} ms per simulated s")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main([]))
