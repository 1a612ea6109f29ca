"""Exports are streamed: their peak memory does not grow with the session's size.

Each export runs in a fresh child process that reports its peak resident set
(``VmHWM``: every allocator counts, numpy, Arrow and SQLite alike; unlike
``ru_maxrss`` it does not include the parent's size at fork). A session 5x larger
must not raise the peak by more than a quarter of its data. Both sessions span several
export batches (16 384 rows), so the batch buffers are in both peaks and the difference
is what grows with the size (an export holding a stream would add 4/5 of the data).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from server.storage import DataRoot, SessionStore

CHILD = """
import sys
from server.storage.export import export_session
for fmt in ("parquet", "csv"):
    export_session(sys.argv[1], fmt, sys.argv[2] + "/" + fmt)
hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM:")][0]
print(int(hwm.split()[1]) * 1024)
"""


def _session(root: DataRoot, sid: str, rows: int) -> SessionStore:
    store = root.create_session(sid, "M01")
    names = store.streams["state"].names
    rng = np.random.default_rng(0)
    block = {n: rng.standard_normal(1000) for n in names}  # random: no compression shortcut
    with store.writer() as w:
        for i in range(0, rows, 1000):
            w.append_samples("state", (i + np.arange(1000)) / 1000, block)
    return store


def _peak_bytes(store: SessionStore, out: Path) -> int:
    res = subprocess.run(
        [sys.executable, "-c", CHILD, str(store.folder), str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return int(res.stdout.split()[-1])


@pytest.mark.slow
def test_export_peak_memory_does_not_scale_with_session_size(tmp_path: Path) -> None:
    root = DataRoot(tmp_path / "sessions")
    root.add_participant("M01")
    # 200 000 and 40 000 rows (was 400 000 and 4 000: a small session under one batch put
    # the ~12 MB of batch buffers into the difference, against a 17 MB bound).
    rows = 200_000
    data_bytes = rows * (len(root.create_session("probe", "M01").streams["state"].names) + 1) * 8
    small = _peak_bytes(_session(root, "small", rows // 5), tmp_path / "small")
    big = _peak_bytes(_session(root, "big", rows), tmp_path / "big")
    assert (tmp_path / "big" / "csv" / "state.csv").stat().st_size > data_bytes  # all written
    print(
        f"peak RSS: small {small / 1e6:.0f} MB, big {big / 1e6:.0f} MB,"
        f" data {data_bytes / 1e6:.0f} MB"
    )
    assert big - small < data_bytes / 4
