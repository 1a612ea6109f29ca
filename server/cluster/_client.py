"""A Dask client: of a running scheduler, or of an embedded LocalCluster.

The embedded cluster has one worker *process* per core, each with one thread: a
participant's simulation and M's training are CPU-bound Python and numba code that
would share one interpreter lock in threads. Workers have no memory limit: a
participant's memory is not Dask's data, and a nanny restarting a worker at a
limit would rerun a long task for no reason. No dashboard is started, and the
scheduler's HTTP routes take a random local port (no fixed port to claim on a shared
machine). A worker process ends when the process that started the
cluster dies (distributed's nanny watches its parent), so a killed study leaves no
simulating orphans.

``allowed_failures``: how many worker deaths a task may survive before the
scheduler gives it up (``KilledWorker``); each death reruns the task on a live
worker. Only for an embedded cluster: a real scheduler keeps its own setting.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

DEFAULT_ALLOWED_FAILURES = 3  # distributed's own default, stated here because tests lower it


def default_workers() -> int:
    """Worker processes of an embedded cluster: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


@contextmanager
def open_client(
    scheduler: str | None = None,
    workers: int | None = None,
    *,
    allowed_failures: int = DEFAULT_ALLOWED_FAILURES,
) -> Iterator[Any]:
    """A ``distributed.Client`` for the ``with`` block; closed (and an embedded cluster
    shut down) at its end. ``scheduler``: an address such as ``tcp://host:8786`` (the
    cluster's workers must see the data root at the same path); None: an embedded
    ``LocalCluster`` of ``workers`` processes (default :func:`default_workers`)."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        client = Client(scheduler)
        try:
            yield client
        finally:
            client.close()
        return
    n = default_workers() if workers is None else int(workers)
    if n < 1:
        raise ValueError(f"workers: must be >= 1, got {n}")
    with dask.config.set({"distributed.scheduler.allowed-failures": int(allowed_failures)}):
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            memory_limit=0,
            dashboard_address=None,
            # The scheduler serves its health routes over HTTP even without a dashboard,
            # by default on port 8787: a random local port instead, so two studies (or a
            # researcher's own cluster) on one machine do not collide.
            scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
            silence_logs=logging.ERROR,
        )
        try:
            client = Client(cluster)
            try:
                yield client
            finally:
                client.close()
        finally:
            cluster.close()
