"""Tasks on Dask (``dask.distributed``): the in-silico study's participants, sweep
points and the analysis's sessions.

- :func:`open_client` -- a client of a running scheduler (``--scheduler ADDRESS``) or
  of an embedded ``LocalCluster`` (one single-threaded worker process per core);
- :func:`run_tasks` -- named tasks on a client, their progress messages handed to the
  caller's ``on_message`` as they come, results by name; a task whose worker died
  more often than the scheduler allows, or that raised, is reported by name
  (:class:`TasksFailedError`), never silently dropped.
"""

from ._client import default_workers, open_client
from ._tasks import Report, TaskFailure, TasksFailedError, run_tasks

__all__ = [
    "Report",
    "TaskFailure",
    "TasksFailedError",
    "default_workers",
    "open_client",
    "run_tasks",
]
