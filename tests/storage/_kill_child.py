"""Child process of the kill test: a real-time 1 kHz loop writing a session until killed.

Usage: python _kill_child.py DATA_ROOT [WRITE_MODE]  (the writer's mode, default "live")

Every tick (1 ms, paced by the wall clock) appends one state row with
t_s = k / 1000; every 5th tick one EMG row. Trials last 400 ms: trial_start at
tick 0, a ``cue`` at tick 200, trial_end at tick 399, each waited for (durable)
and then reported on stdout as ``COMMITTED <kind> <trial> <t_s>``. Every 10
ticks it prints ``HB <t_s>``: samples up to t_s have been handed to the writer.
"""

from __future__ import annotations

import sys
import threading
import time

from server.storage import BlockProgress, DataRoot, Trial

TRIAL_TICKS = 400


def say(*parts: object) -> None:
    sys.stdout.write(" ".join(map(str, parts)) + "\n")
    sys.stdout.flush()


def main(root_dir: str, mode: str = "live") -> None:
    root = DataRoot(root_dir)
    root.add_participant("K01")
    store = root.create_session("kill", "K01")
    state_names = store.streams["state"].names
    emg_names = store.streams["emg"].names
    w = store.writer(mode=mode)
    w.block_progress(BlockProgress(0, "started", 0.0, name="reach"), wait=True)
    say("READY")
    pace = threading.Event()  # never set: its wait() is a timed pause
    wall0 = time.perf_counter()
    k = 0
    while True:
        t = k / 1000
        trial, phase = divmod(k, TRIAL_TICKS)
        row = {n: float(k) for n in state_names}
        row["trial_index"] = float(trial)
        w.append_samples("state", t, row)
        if k % 5 == 0:
            w.append_samples("emg", t, {n: float(k % 256 - 128) for n in emg_names})
        if phase == 0:
            w.start_trial(0, trial, t, payload={"method": "M", "target_rad": 0.3}, wait=True)
            say("COMMITTED trial_start", trial, t)
        elif phase == TRIAL_TICKS // 2:
            w.append_event("cue", t, block_index=0, trial_index=trial, wait=True)
            say("COMMITTED cue", trial, t)
        elif phase == TRIAL_TICKS - 1:
            w.end_trial(Trial(0, trial, "success", trial * TRIAL_TICKS / 1000, t, "M"), wait=True)
            say("COMMITTED trial_end", trial, t)
        if k % 10 == 0:
            say("HB", t)
        k += 1
        delay = wall0 + k / 1000 - time.perf_counter()
        if delay > 0:
            pace.wait(delay)


if __name__ == "__main__":
    main(*sys.argv[1:3])
