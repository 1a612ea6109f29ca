"""Storage throughput: a simulated session written through SessionWriter.

Fast run (default two hours): 8-channel EMG at 200 Hz, features at 25 Hz and the
20-column loop state at 1 kHz, handed to the writer in 10 ms batches, with a
trial every 4 s (start, two cues, end), block progress every 30 trials and a
questionnaire after each block, written as fast as the writer takes it. The
producer yields while more than 2048 batches are queued: in one process a
producer that never sleeps starves the writer thread of the GIL, which a real
1 kHz loop (asleep most of each tick) does not.

Real-time run (default 3 s): the same streams paced by the wall clock, one
``append_samples`` per stream every 10 ms, to measure the CPU a live session
costs.

Reports wall time vs session time, CPU time, the cost of one ``append_samples``
call, database size and export time; the last line is the headline ratio.

Per-trial reads (``--read-trials``, default 160; 0: skip): a session of that many
4 s trials of the 1 kHz state, stored as chunks of ``--read-chunk-rows`` rows (64:
~10 000 chunks for 160 trials, the count the analysis met), read back one trial
window at a time with ``read_stream``, as the analysis and the report do. Timed
three ways on the same file: the chunk selection this version uses, the same
without the span index (a session stored by an earlier version and opened where it
cannot be written), and the full scan the selection was before (kept here, in
:func:`_scan_select`, as the reference). All three must give the same samples.

    impedance-lab bench storage [--minutes 120] [--batch-ms 10] [--realtime-s 3]
                                [--export parquet|csv|bids|none]
                                [--read-trials 160] [--read-chunk-rows 64] [--reads-only]
"""

from __future__ import annotations

import argparse
import hashlib
import shutil
import sqlite3
import sys
import tempfile
import time
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np

from server.storage import Answer, BlockProgress, DataRoot, SessionStore, Trial, _read
from server.storage.export import export_session

EMG_HZ, FEAT_HZ, LOOP_HZ = 200, 25, 1000
BACKLOG_LIMIT = 2048
POOL = 16_384  # distinct random batches


def _parse(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="impedance-lab bench storage")
    p.add_argument("--minutes", type=float, default=120.0, help="simulated session length")
    p.add_argument("--batch-ms", type=int, default=10, help="ms of samples per append call")
    p.add_argument("--realtime-s", type=float, default=3.0, help="real-time run length (0: skip)")
    p.add_argument("--export", choices=("parquet", "csv", "bids", "none"), default="parquet")
    p.add_argument("--dir", type=Path, default=None, help="work folder (default: a temp dir)")
    p.add_argument("--keep", action="store_true", help="keep the sessions after the run")
    p.add_argument("--read-trials", type=int, default=160, help="per-trial reads (0: skip)")
    p.add_argument("--read-chunk-rows", type=int, default=64, help="rows per stored chunk")
    p.add_argument("--reads-only", action="store_true", help="only the per-trial reads")
    return p.parse_args(argv)


def _du(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


class _Session:
    """Synthetic data for one session: a pool of random batches cycled with advancing times
    (generating data must not be what is measured; the pool is large enough, ~1.3 MB per
    column, that the parquet compressor does not see the repetition)."""

    def __init__(self, store: SessionStore, batch_ms: int, pool: int = POOL) -> None:
        rng = np.random.default_rng(0)
        self.batch_ms = batch_ms
        rows, emg_rows = batch_ms * LOOP_HZ // 1000, batch_ms * EMG_HZ // 1000
        names = store.streams["state"].names
        values = rng.standard_normal((pool, len(names), rows))
        self.states = [dict(zip(names, v, strict=True)) for v in values]
        names = store.streams["emg"].names
        values = rng.integers(-128, 128, (pool, len(names), emg_rows)).astype(float)
        self.emgs = [dict(zip(names, v, strict=True)) for v in values]
        self.feat = {n: float(rng.random()) for n in store.streams["features"].names}
        self.tick = np.arange(rows) / LOOP_HZ
        self.emg_tick = np.arange(emg_rows) / EMG_HZ
        self.feat_every = max(1, 1000 // FEAT_HZ // batch_ms)
        self.trial_every = 4000 // batch_ms
        self.trial = self.block = 0
        self.call_ns: list[int] = []
        self.dropped = 0

    def step(self, w: Any, k: int) -> None:
        """Hand over batch ``k`` and the events due in it."""
        t0 = k * self.batch_ms / 1000
        c0 = time.perf_counter_ns()
        ok = w.append_samples("state", t0 + self.tick, self.states[k % len(self.states)])
        self.call_ns.append(time.perf_counter_ns() - c0)
        ok &= w.append_samples("emg", t0 + self.emg_tick, self.emgs[k % len(self.emgs)])
        if k % self.feat_every == 0:
            ok &= w.append_samples("features", t0, self.feat)
        self.dropped += not ok
        phase, b, tr = k % self.trial_every, self.block, self.trial
        if phase == 0:
            if tr == 0:
                w.block_progress(BlockProgress(b, "started", t0, name=f"reach{b}"))
            w.start_trial(b, tr, t0, payload={"method": "M", "target_rad": 0.3})
        elif phase in (self.trial_every // 3, 2 * self.trial_every // 3):
            w.append_event("cue", t0, block_index=b, trial_index=tr)
        elif phase == self.trial_every - 1:
            w.end_trial(Trial(b, tr, "success", t0 - 3.99, t0, "M", measures={"TR_s": 1.2}))
            self.trial += 1
            if self.trial == 30:
                w.block_progress(BlockProgress(b, "completed", t0))
                items = [Answer("post", b, f"Q{i}", "good", i, "t", "t") for i in range(1, 7)]
                w.append_answers(items, wait=False)
                self.block, self.trial = b + 1, 0


def _fast(store: SessionStore, args: argparse.Namespace) -> dict[str, float]:
    sim = _Session(store, args.batch_ms)
    n_batches = int(args.minutes * 60_000 / args.batch_ms)
    waits = 0
    w = store.writer()
    wall0, cpu0 = time.perf_counter(), time.process_time()
    for k in range(n_batches):
        while w.backlog > BACKLOG_LIMIT:
            waits += 1
            time.sleep(0.001)  # let the writer thread have the GIL
        sim.step(w, k)
    w.close()
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    st = w.stats()
    ns = np.array(sim.call_ns)
    return {
        "wall_s": wall, "cpu_s": cpu, "sim_s": args.minutes * 60, "waits": waits,
        "p50_us": float(np.percentile(ns, 50) / 1e3), "p99_us": float(np.percentile(ns, 99) / 1e3),
        "dropped": st.dropped_batches, "state": st.committed_rows["state"],
        "emg": st.committed_rows["emg"], "commits": st.commits,
        "trials": sim.block * 30 + sim.trial,
        "max_commit_ms": st.max_commit_s * 1e3,
    }  # fmt: skip


def _realtime(store: SessionStore, seconds: float) -> dict[str, float]:
    sim = _Session(store, 10, pool=64)
    w = store.writer()
    n = int(seconds * 100)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    for k in range(n):
        sim.step(w, k)
        delay = wall0 + (k + 1) * 0.01 - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    w.close()
    ns = np.array(sim.call_ns)
    st = w.stats()
    return {
        "wall_s": wall, "cpu_s": cpu, "commits": st.commits, "dropped": st.dropped_batches,
        "p50_us": float(np.percentile(ns, 50) / 1e3), "p99_us": float(np.percentile(ns, 99) / 1e3),
    }  # fmt: skip


TRIAL_S, READ_BATCH_S = 4.0, 8.0  # trial length; session time per append in the reads case


def _scan_select(
    conn: sqlite3.Connection, stream: str, t0: float | None, t1: float | None
) -> sqlite3.Cursor:
    """The chunk selection before the span index (reference): every chunk is looked at.
    (It returned ``n_rows, t_blob, data_blob``; the chunk's ``t0_s, t1_s`` are read now too,
    to skip the mask of a chunk wholly inside the range.)"""
    where, args = [], []
    if t0 is not None:
        where.append("t1_s >= ?")
        args.append(float(t0))
    if t1 is not None:
        where.append("t0_s <= ?")
        args.append(float(t1))
    sql = f"SELECT n_rows, t0_s, t1_s, t_blob, data_blob FROM {stream}"
    if where:
        sql += " WHERE " + " AND ".join(where)
    return conn.execute(sql + " ORDER BY seq", args)


def _reads_session(root: DataRoot, n_trials: int, chunk_rows: int) -> tuple[SessionStore, list]:
    """A session of ``n_trials`` back-to-back 4 s trials of the state at 1 kHz, and the
    trial windows ``(t0_s, t1_s)`` (the last sample of one trial is not in the next)."""
    store = root.create_session("reads", "B01")
    rng = np.random.default_rng(1)
    names = store.streams["state"].names
    n_rows = round(n_trials * TRIAL_S * LOOP_HZ)
    per = int(READ_BATCH_S * LOOP_HZ)
    with store.writer(max_chunk_rows=chunk_rows) as w:
        for i in range(0, n_rows, per):
            t = np.arange(i, min(i + per, n_rows)) / LOOP_HZ
            w.append_rows([("state", t, rng.standard_normal((t.shape[0], len(names))))])
    windows = [(k * TRIAL_S, (k + 1) * TRIAL_S - 0.5 / LOOP_HZ) for k in range(n_trials)]
    return store, windows


def _time_reads(store: SessionStore, windows: list) -> tuple[float, float, str]:
    """(wall s, CPU s, sha256 of what was read) of one ``read_stream`` per window."""
    h = hashlib.sha256()
    wall0, cpu0 = time.perf_counter(), time.process_time()
    for t0, t1 in windows:
        t, cols = store.read_stream("state", t0, t1)
        h.update(t.tobytes())
        for v in cols.values():
            h.update(v.tobytes())
    return time.perf_counter() - wall0, time.process_time() - cpu0, h.hexdigest()


def _reads(root: DataRoot, work: Path, n_trials: int, chunk_rows: int) -> None:
    store, windows = _reads_session(root, n_trials, chunk_rows)
    with sqlite3.connect(store.db_path) as conn:
        n_chunks = conn.execute("SELECT COUNT(*) FROM state").fetchone()[0]
    # The same file as an earlier version stored it (no span index), opened where it
    # cannot be written (so the migration on open does not add the index back).
    old_folder = work / "reads_old"
    shutil.copytree(store.folder, old_folder)
    with sqlite3.connect(old_folder / "session.sqlite") as conn:
        for name in store.streams:
            conn.execute(f"DROP INDEX {name}_ix2")
    with mock.patch("server.storage._store.add_indexes", return_value=False):
        old = SessionStore.open(old_folder)
    cases = [("span index (now)", store, None), ("no span index (older file)", old, None),
             ("full scan (before)", store, _scan_select)]  # fmt: skip
    print(
        f"per-trial reads       : {n_trials} trials of {TRIAL_S:.0f} s, state stream"
        f" {n_chunks} chunks of {chunk_rows} rows, one read_stream per trial"
    )
    digests = set()
    for label, st, select in cases:
        with mock.patch.object(_read, "_select_chunks", select or _read._select_chunks):
            _time_reads(st, windows[:2])  # warm the page cache and the statement cache
            wall, cpu, digest = _time_reads(st, windows)
            # 0.1 s windows: little data per read, so mostly the chunk selection's cost
            _, cpu_short, digest_short = _time_reads(st, [(a, a + 0.1) for a, _ in windows])
        digests.add((digest, digest_short))
        print(
            f"  {label:<26}: {1e3 * cpu / n_trials:7.2f} ms CPU per trial"
            f" ({1e3 * wall / n_trials:.2f} ms wall), {cpu:.2f} s CPU for all;"
            f" 0.1 s windows {1e3 * cpu_short / n_trials:.2f} ms CPU each"
        )
    print(f"  same samples in all three: {len(digests) == 1}")
    if len(digests) != 1:
        raise SystemExit("the three chunk selections read different samples")


def main(argv: list[str]) -> int:
    args = _parse(argv)
    work = Path(tempfile.mkdtemp(prefix="bench_storage_", dir=args.dir))
    try:
        root = DataRoot(work / "sessions")
        root.add_participant("B01")
        if args.read_trials > 0:
            _reads(root, work, args.read_trials, args.read_chunk_rows)
        if args.reads_only:
            return 0
        if args.realtime_s > 0:
            rt = _realtime(root.create_session("realtime", "B01"), args.realtime_s)
            print(
                f"real-time run         : {rt['wall_s']:.1f} s, CPU {rt['cpu_s']:.2f} s ="
                f" {100 * rt['cpu_s'] / rt['wall_s']:.1f}% of one core (loop-side appends"
                f" included), {rt['commits']:.0f} commits, {rt['dropped']:.0f} dropped,"
                f" append p50 {rt['p50_us']:.1f} us p99 {rt['p99_us']:.1f} us"
            )
        store = root.create_session("bench", "B01")
        r = _fast(store, args)
        size = _du(store.folder)
        print(f"simulated session     : {r['sim_s'] / 60:.1f} min, batches of {args.batch_ms} ms")
        print(
            f"rows written          : state {r['state']:.0f}, emg {r['emg']:.0f},"
            f" trials {r['trials']:.0f}, commits {r['commits']:.0f},"
            f" longest commit {r['max_commit_ms']:.0f} ms"
        )
        print(f"dropped batches       : {r['dropped']:.0f} (producer back-off waits {r['waits']})")
        print(
            f"append_samples(state) : p50 {r['p50_us']:.1f} us, p99 {r['p99_us']:.1f} us"
            f" ({args.batch_ms} rows x 20 columns)"
        )
        print(f"write wall time       : {r['wall_s']:.2f} s")
        print(
            f"write CPU time        : {r['cpu_s']:.2f} s (process, all threads) ="
            f" {100 * r['cpu_s'] / r['sim_s']:.2f}% of the session's duration"
        )
        print(f"database size         : {size / 1e6:.0f} MB ({size / r['sim_s'] / 1e3:.0f} kB/s)")
        print(f"integrity_check       : {store.integrity_check()}")
        if args.export != "none":
            out = work / f"export_{args.export}"
            e0, c0 = time.perf_counter(), time.process_time()
            export_session(store, args.export, out)
            e_wall, e_cpu = time.perf_counter() - e0, time.process_time() - c0
            print(
                f"export {args.export:<15}: {e_wall:.2f} s wall, {e_cpu:.2f} s CPU,"
                f" {_du(out) / 1e6:.0f} MB"
            )
        print(
            f"storage write speed: {r['sim_s'] / r['wall_s']:.0f}x real time"
            f" ({r['wall_s']:.1f} s wall for {r['sim_s'] / 60:.0f} min of session)"
        )
    finally:
        if args.keep:
            print(f"kept {work}")
        else:
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
