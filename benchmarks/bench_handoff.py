"""``impedance-lab bench handoff``: what handing samples and rows to storage costs a tick.

Drives a real ``LiveSession`` (real ``SessionStore`` and ``SessionWriter``) with the
data the in-silico trials give it per 16 ms engine tick: 16 ``state`` rows written as
a block (``reserve``/``commit``, as the trial stretches do), 3-4 raw EMG samples of 8
channels (200 Hz), a raw and a normalised feature row every 40 ms, ``maybe_flush``
at the end of the tick, and an event every 4 s (a durable commit). Between ticks the
loop thread busy-waits ``--tick-us`` of wall time, holding the GIL as the engine's
Python does, so that the writer thread sees the demo's pace (about 60x real time).

Each mode of ``--modes`` runs in turn, ``--repeat`` times, alternating (the same
minutes of a shared machine): ``live`` is the live server's engine (hand-off every
40 ms, every record wakes the writer, DESIGN §4's durability); ``headless`` the
headless engine's hand-off before its own write settings (every 0.5 s, records ride
the interval commit); ``insilico`` the headless engine today (``HeadlessEngine``'s
``write_mode``: a rollback journal, no fsync, 200 ms commits). Further names try
single settings on top of ``headless`` or ``insilico`` (see ``CANDIDATES``).

Reports, per tick: the loop thread's CPU inside the hand-off calls (``thread_time``):
the rows (``reserve``/``commit``, ``store_raw``, ``store_features``) and
``maybe_flush`` (the joins and the writer's queue); and the writer thread's CPU
(``SessionWriter.stats()``), which a profile of the loop's thread does not show, by
part: chunk INSERTs, records, COMMIT (WAL frames, fsync, checkpoints), the rest
(waiting, draining, the close's checkpoint). Reads the stored streams back, checks
their row counts, and checks that every mode stored the same rows as the first.

    impedance-lab bench handoff [--sim-s 120] [--tick-us 250] [--repeat 3]
                                [--modes live,headless,insilico]
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from dataclasses import replace
from hashlib import sha256
from pathlib import Path
from types import SimpleNamespace
from typing import Any, NamedTuple

import numpy as np

from server.demo._engine import HEADLESS_FLUSH_S, HEADLESS_WRITE_MODE
from server.runtime._faults import FaultLog
from server.runtime._session import FLUSH_S, LiveSession
from server.runtime._streams import session_streams
from server.storage import DataRoot, SessionStore, WriteSettings, write_settings
from server.storage._write_settings import LIVE_WRITES

TICK_MS, EMG_HZ, FEAT_MS, EVENT_EVERY_MS = 16, 200, 40, 4000


class Mode(NamedTuple):  # not a dataclass: the bench loader does not register the module
    """One way of storing: the session's hand-off period, the writer's wake and mode."""

    flush_s: float
    records_wake: bool
    writes: WriteSettings
    max_chunk_rows: int = 4096  # SessionWriter's default
    commit_interval_s: float | None = None  # None: the write settings' (50 ms live)


def _headless(**settings: Any) -> Mode:
    return Mode(HEADLESS_FLUSH_S, False, replace(LIVE_WRITES, name="candidate", **settings))


MODES: dict[str, Mode] = {
    "live": Mode(FLUSH_S, True, LIVE_WRITES),
    "headless": Mode(HEADLESS_FLUSH_S, False, LIVE_WRITES),
    "insilico": Mode(HEADLESS_FLUSH_S, False, write_settings(HEADLESS_WRITE_MODE)),
}
# single settings beside "headless", to see what each one gives
CANDIDATES: dict[str, Mode] = {
    "sync-off": _headless(sync_samples="OFF", sync_records="OFF"),
    "ckpt-4096": _headless(wal_autocheckpoint_pages=4096),
    "ckpt-0": _headless(wal_autocheckpoint_pages=0),  # one checkpoint, at close
    "cache-16m": _headless(cache_kib=16384),
    "truncate-off": _headless(journal_mode="TRUNCATE", sync_samples="OFF", sync_records="OFF"),
    "memory-off": _headless(journal_mode="MEMORY", sync_samples="OFF", sync_records="OFF"),
    # bigger chunks (fewer INSERTs) beside the in-silico settings
    "insilico-16k": Mode(HEADLESS_FLUSH_S, False, write_settings(HEADLESS_WRITE_MODE), 16384),
    # the in-silico settings with the live 50 ms commits (theirs: 200 ms)
    "insilico-50ms": Mode(
        HEADLESS_FLUSH_S, False, write_settings(HEADLESS_WRITE_MODE), commit_interval_s=0.05
    ),
    "truncate-off-c16m": _headless(
        journal_mode="TRUNCATE", sync_samples="OFF", sync_records="OFF", cache_kib=16384
    ),
}


def _run(root: DataRoot, sid: str, sim_s: float, tick_us: float, mode: Mode) -> dict[str, Any]:
    store = root.create_session(sid, "B01", streams=session_streams(8, float(EMG_HZ)))
    writer = store.writer(
        records_wake=mode.records_wake,
        mode=mode.writes,
        max_chunk_rows=mode.max_chunk_rows,
        commit_interval_s=mode.commit_interval_s,
    )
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
        flush_s=mode.flush_s,
    )
    rng = np.random.default_rng(0)
    block = rng.standard_normal((TICK_MS, len(s.state_rows.columns)))
    emg_pool = rng.integers(-128, 128, (64, 4, 8)).astype(np.float64)
    feat = rng.random((1, 8))
    n_ticks = int(sim_s * 1000) // TICK_MS
    emg_next = 0  # index of the next EMG sample (200 Hz)
    feat_next_ms = FEAT_MS
    cpu_rows = cpu_flush = 0.0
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
        c1 = time.thread_time()
        s.maybe_flush(t)
        c2 = time.thread_time()
        cpu_rows += c1 - c0
        cpu_flush += c2 - c1
        while time.perf_counter() < spin_until:
            pass
    s.flush_rows()
    writer.close()
    st = writer.stats()
    t_s, _ = store.read_stream("state")
    emg_t, _ = store.read_stream("emg")
    if t_s.shape[0] != n_ticks * TICK_MS or emg_t.shape[0] != emg_next:
        raise RuntimeError(f"stored {t_s.shape[0]} state rows and {emg_t.shape[0]} EMG samples")
    parts = st.cpu_parts
    return {"ticks": n_ticks, "rows_s": cpu_rows, "flush_s": cpu_flush,
            "writer_s": st.cpu_s, "chunks_s": parts["chunks"], "records_s": parts["records"],
            "commit_s": parts["commit"], "commits": st.commits, "dropped": st.dropped_batches,
            "digest": _digest(store)}  # fmt: skip


def _digest(store: SessionStore) -> str:
    """sha256 over every stream's samples and the events' kinds, times and payloads."""
    h = sha256()
    for name in sorted(store.streams):
        t_s, cols = store.read_stream(name)
        h.update(name.encode() + t_s.tobytes())
        for key in sorted(cols):
            h.update(key.encode() + cols[key].tobytes())
    for ev in store.events():
        if ev.kind == "bench_event":
            h.update(repr((ev.t_s, ev.payload)).encode())
    return h.hexdigest()[:16]


_COLS = ("rows", "flush", "writer", "chunks", "records", "commit")


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(
        prog="impedance-lab bench handoff", description=__doc__.split("\n")[0]
    )
    p.add_argument("--sim-s", type=float, default=120.0, help="simulated seconds per run")
    p.add_argument("--tick-us", type=float, default=250.0, help="wall time per tick [us]")
    p.add_argument("--repeat", type=int, default=3, help="runs of each mode (best: headline)")
    p.add_argument("--modes", default="live,headless,insilico",
                   help=f"comma-separated, of {sorted(MODES | CANDIDATES)}")  # fmt: skip
    args = p.parse_args(argv)
    known = MODES | CANDIDATES
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    if not modes or (unknown := [m for m in modes if m not in known]):
        p.error(f"--modes: unknown {unknown if modes else 'none given'}; known {sorted(known)}")
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f};"
          f" {args.sim_s:g} sim s per run, {args.tick_us:g} us per {TICK_MS} ms tick")  # fmt: skip
    print(
        "CPU per tick [us]: loop thread = rows + flush; writer thread, of it chunk INSERTs,"
        " records, COMMIT"
    )
    work = Path(tempfile.mkdtemp(prefix="bench_handoff_"))
    best: dict[str, dict[str, float]] = {}
    digests: dict[str, str] = {}
    try:
        root = DataRoot(work / "sessions")
        root.add_participant("B01")
        for i in range(args.repeat):
            for name in modes:
                r = _run(root, f"handoff{i}_{name.replace('-', '_')}", args.sim_s,
                         args.tick_us, known[name])  # fmt: skip
                us = {k: 1e6 * r[k + "_s"] / r["ticks"] for k in _COLS}
                us["total"] = us["rows"] + us["flush"] + us["writer"]
                digests.setdefault(name, r["digest"])
                print(f"run {i} {name:<12} loop {us['rows']:5.1f} + {us['flush']:5.1f},"
                      f" writer {us['writer']:5.1f} (chunks {us['chunks']:4.1f}, records"
                      f" {us['records']:4.1f}, commit {us['commit']:5.1f}) = {us['total']:5.1f};"
                      f" {r['commits']} commits, {r['dropped']} dropped")  # fmt: skip
                if name not in best or us["total"] < best[name]["total"]:
                    best[name] = us
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if len(set(digests.values())) != 1:
        print(f"STORED ROWS DIFFER between modes: {digests}")
        return 1
    print(f"stored rows and events (every mode): {next(iter(digests.values()))}")
    per_s = 1000 / TICK_MS / 1000  # ms of CPU per sim s from us per tick
    for name in modes:
        b = best[name]
        print(f"headline {name}: storage {b['total']:.1f} us of CPU per {TICK_MS} ms tick"
              f" (loop {b['rows'] + b['flush']:.1f} + writer {b['writer']:.1f}),"
              f" {b['total'] * per_s:.2f} ms per simulated s")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main([]))
