"""The demo's Dask workers end when the demo process is killed (they would go on
simulating into the data root). distributed's nanny ties each worker process to its
parent; this checks it for the embedded cluster the demo opens (``open_client``)."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.timeout(120)
def test_a_worker_of_a_killed_demo_ends(tmp_path: Path) -> None:
    # A parent that opens the demo's embedded cluster with one worker, prints the
    # worker's pid and blocks. Nothing here sleeps: the test waits on the pipe and on
    # the worker's pidfd.
    script = textwrap.dedent(
        """
        import os, threading
        from server.cluster import open_client

        if __name__ == "__main__":
            with open_client(workers=1) as client:
                print(client.submit(os.getpid, pure=False).result(), flush=True)
                threading.Event().wait()
        """
    )
    main = tmp_path / "parent.py"
    main.write_text(script)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, str(main)], cwd=tmp_path, env=env, stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout is not None
        worker = int(proc.stdout.readline())
        assert worker != proc.pid
        fd = os.pidfd_open(worker)
        try:
            proc.send_signal(signal.SIGKILL)
            proc.wait(10)
            # A pidfd becomes readable when its process ends.
            ready, _, _ = select.select([fd], [], [], 30.0)
            assert ready, "the worker outlived the killed demo"
        finally:
            os.close(fd)
    finally:
        if proc.poll() is None:
            proc.kill()
