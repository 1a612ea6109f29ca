"""The kill test: SIGKILL a real process mid-trial, then reopen, check, recover and resume.

Bound checked: every sample handed to the writer at least ``LOSS_BOUND_S`` =
0.1 s before the last heartbeat the child printed is committed, every record
whose commit the child reported is present, and the stored samples are an
unbroken prefix of what was written (no gaps).
"""

from __future__ import annotations

import os
import selectors
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from server.storage import INSILICO_WRITES, TRIAL_INTERRUPTED, DataRoot, Trial

CHILD = Path(__file__).with_name("_kill_child.py")
LOSS_BOUND_S = 0.1  # the design's "at most the last ~100 ms"
TIMEOUT_S = 60.0  # generous: only reached if the child hangs


class LineReader:
    """Lines of a child's stdout, read with a deadline (select, no sleeping)."""

    def __init__(self, proc: subprocess.Popen[bytes]) -> None:
        self.proc = proc
        self.lines: list[str] = []
        self._buf = b""
        self._sel = selectors.DefaultSelector()
        assert proc.stdout is not None
        self._fd = proc.stdout.fileno()
        self._sel.register(self._fd, selectors.EVENT_READ)

    def _read_some(self, timeout_s: float) -> bool:
        if not self._sel.select(timeout_s):
            return True
        data = os.read(self._fd, 65536)
        if not data:
            return False
        self._buf += data
        *done, self._buf = self._buf.split(b"\n")
        self.lines += [d.decode() for d in done]
        return True

    def wait_for(self, pred: Callable[[str], bool]) -> str:
        deadline = time.monotonic() + TIMEOUT_S
        seen = 0
        while True:
            for line in self.lines[seen:]:
                if pred(line):
                    return line
            seen = len(self.lines)
            left = deadline - time.monotonic()
            if left <= 0 or not self._read_some(min(left, 1.0)):
                err = self.proc.stderr.read().decode() if self.proc.poll() is not None else ""
                pytest.fail(f"child did not report in time; last lines {self.lines[-3:]} {err}")

    def drain(self) -> None:
        """Read what the dead child left in the pipe, up to end of file."""
        deadline = time.monotonic() + TIMEOUT_S
        while (left := deadline - time.monotonic()) > 0 and self._read_some(left):
            pass


# "insilico": the headless engine's writer (rollback journal, no fsync) survives a killed
# process the same way (a rerun task continues its session); its bound is its longer
# commit interval plus the same 50 ms of lag. Only a power cut is its further risk.
BOUNDS_S = {"live": LOSS_BOUND_S, "insilico": INSILICO_WRITES.commit_interval_s + 0.05}


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["live", "insilico"])
def test_sigkill_mid_trial_loses_at_most_the_bound_and_resumes(tmp_path: Path, mode: str) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-u", str(CHILD), str(tmp_path), mode],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        out = LineReader(proc)
        out.wait_for(lambda s: s == "READY")
        cue = out.wait_for(lambda s: s.startswith("COMMITTED cue 2 "))
        t_cue = float(cue.split()[-1])
        # Kill 80 ms after the last durable commit (beyond one 50 ms sample commit): samples
        # are in flight and trial 2 (0.8 s to 1.2 s) is open.
        out.wait_for(lambda s: s.startswith("HB ") and float(s.split()[1]) >= t_cue + 0.08)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=TIMEOUT_S)
        out.drain()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL

    store = DataRoot(tmp_path).open_session("kill")
    assert store.integrity_check() == "ok"

    committed = [s.split() for s in out.lines if s.startswith("COMMITTED ")]
    events = {(e.kind, e.trial_index, e.t_s) for e in store.events()}
    for _, kind, trial, t in committed:
        assert (kind, int(trial), float(t)) in events, f"committed {kind} {trial} lost"
    ended = {int(c[2]) for c in committed if c[1] == "trial_end"}
    assert {t.trial_index for t in store.trials() if t.outcome == "success"} == ended
    assert {0, 1} <= ended and 2 not in ended

    t, cols = store.read_stream("state")
    n = t.shape[0]
    np.testing.assert_array_equal(t, np.arange(n) / 1000)  # an unbroken prefix
    np.testing.assert_array_equal(cols["q_r_rad"], np.arange(n, dtype=float))
    last_hb = max(float(s.split()[1]) for s in out.lines if s.startswith("HB "))
    last_event_t = max(float(c[3]) for c in committed)
    assert t[-1] >= last_event_t  # a durable commit flushes the samples before it
    print(f"samples lost before the last heartbeat: {1e3 * (last_hb - t[-1]):.1f} ms")
    assert last_hb - t[-1] <= BOUNDS_S[mode], f"lost {last_hb - t[-1]:.3f} s of samples"

    point = store.recover()
    assert (point.block_index, point.trial_index, point.clean_shutdown) == (0, 2, False)
    (it,) = point.interrupted
    assert (it.block_index, it.trial_index, it.attempt, it.start_t_s) == (0, 2, 0, 0.8)
    assert it.end_t_s == t[-1]
    assert [(e.block_index, e.trial_index) for e in store.events(TRIAL_INTERRUPTED)] == [(0, 2)]
    assert store.integrity_check() == "ok"

    # Resume: trial 2 runs again as attempt 1, and the session then closes cleanly.
    with store.writer() as w:
        w.start_trial(0, 2, t[-1] + 1.0)
        attempt = w.end_trial(Trial(0, 2, "success", t[-1] + 1.0, t[-1] + 1.2), wait=True).result()
    assert attempt == 1
    after = store.recover()
    assert (after.block_index, after.trial_index, after.clean_shutdown) == (0, 3, True)
