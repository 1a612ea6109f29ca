"""Named tasks on a Dask client, with their progress messages and every failure named.

Each task is ``fn(*args, report)``: ``report(msg)`` sends a progress message (a dict
of JSON values) from the worker. Messages travel as Dask events on a topic of this
run (``Worker.log_event``), which works the same on an embedded cluster and a remote
one; the client hands each to ``on_message`` in its event-loop thread, in the order
each worker sent them.

A worker that dies mid-task (killed, out of memory) makes the scheduler run the task
again on a live worker, up to its ``allowed-failures``; a task must therefore be safe
to rerun (the study's participants are: a rerun continues the session the dead worker
left). A task that raises, or that outlived its allowed worker deaths, is not lost:
the other tasks finish, then :class:`TasksFailedError` names every failed task and
why. A worker death is not an error of the task, so it is not retried on exceptions.

A task may have follow-up tasks (``then``), run when a worker is free: the in-silico
study measures each participant's session that way while the last participants
still run.
"""

from __future__ import annotations

import json
import math
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

Report = Callable[[dict[str, Any]], None]


@dataclass(frozen=True, slots=True)
class TaskFailure:
    """One task that did not deliver: its name, and why (one line)."""

    name: str
    reason: str


class TasksFailedError(RuntimeError):
    """Some tasks failed; ``failures`` names each, ``results`` holds the others'."""

    def __init__(self, failures: Sequence[TaskFailure], results: Mapping[str, Any]) -> None:
        self.failures = tuple(failures)
        self.results = dict(results)
        lines = "; ".join(f"{f.name}: {f.reason}" for f in self.failures)
        super().__init__(
            f"{len(self.failures)} of {len(self.failures) + len(results)} failed: {lines}"
        )


def _plain(v: Any) -> Any:
    """A JSON value for numpy scalars and other odd leaves of a message."""
    item = getattr(v, "item", None)
    if callable(item):
        v = item()
        if isinstance(v, float) and not math.isfinite(v):
            return None
        return v
    return str(v)


def plain_message(msg: Mapping[str, Any]) -> dict[str, Any]:
    """``msg`` as plain JSON data (events are msgpack-encoded: numpy values would fail)."""
    return json.loads(json.dumps(msg, default=_plain))


def _on_worker(fn: Callable[..., Any], topic: str, args: tuple[Any, ...]) -> Any:
    """Runs on the worker: ``fn(*args, report)`` with ``report`` logging to ``topic``."""
    from distributed import get_worker

    worker = get_worker()

    def report(msg: dict[str, Any]) -> None:
        worker.log_event(topic, plain_message(msg))

    return fn(*args, report)


def _reason(exc: BaseException) -> str:
    from distributed import KilledWorker

    if isinstance(exc, KilledWorker):
        return (
            "its worker died (killed, or out of memory) more often than the scheduler"
            " allows; what it wrote so far is kept"
        )
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"


def _threads(client: Any) -> int:
    """Worker threads of the cluster now (a real cluster's workers may come and go)."""
    return int(sum(client.nthreads().values()))


Follow = Callable[[str, Any], Sequence[tuple[str, Callable[..., Any], tuple[Any, ...]]]]


def run_tasks(
    client: Any,
    fn: Callable[..., Any],
    tasks: Sequence[tuple[str, tuple[Any, ...]]],
    on_message: Report,
    *,
    on_result: Callable[[str, Any], None] | None = None,
    then: Follow | None = None,
) -> dict[str, Any]:
    """Run ``fn(*args, report)`` for each ``(name, args)`` of ``tasks`` on ``client``
    (names unique); returns ``{name: result}``. ``on_result(name, result)`` as each
    finishes. Raises :class:`TasksFailedError` after the others finished if any failed.

    ``then(name, result)``: follow-up tasks ``(name, fn, args)`` of a task that
    delivered, run on the same cluster when a worker would otherwise idle (see
    :func:`_threads`). Their results and failures are reported like the others', under
    their own names, after the first tasks' in the returned dict.
    """
    from distributed import as_completed

    names = [n for n, _ in tasks]
    if len(set(names)) != len(names):
        raise ValueError("task names must be unique")
    run = uuid.uuid4().hex[:12]
    topic = f"impedance-lab-{run}"
    client.subscribe_topic(topic, lambda event: on_message(event[1]))
    results: dict[str, Any] = {}
    failures: list[TaskFailure] = []
    try:
        futures = {
            client.submit(_on_worker, fn, topic, args, key=f"{name}-{run}", pure=False): name
            for name, args in tasks
        }
        pending = as_completed(futures)
        held: list[tuple[str, Callable[..., Any], tuple[Any, ...]]] = []
        finished = 0

        def release() -> None:
            # A follow-up is submitted only while fewer tasks run than the cluster has
            # threads. Submitted at once, the scheduler would place it on a worker busy
            # with a long first task (each task has its own name, so Dask does not
            # queue them, and work stealing seldom moves them), where it waits while
            # another worker idles.
            while held and len(futures) - finished < max(1, _threads(client)):
                f_name, f_fn, f_args = held.pop(0)
                key = f"{f_name}-{run}"
                follow = client.submit(_on_worker, f_fn, topic, f_args, key=key, pure=False)
                futures[follow] = f_name
                pending.add(follow)  # type: ignore[no-untyped-call]

        for fut in pending:
            finished += 1
            name = futures[fut]
            try:
                res = fut.result()
            except Exception as exc:
                failures.append(TaskFailure(name, _reason(exc)))
            else:
                results[name] = res
                if on_result is not None:
                    on_result(name, res)
                for follow_up in then(name, res) if then is not None else ():
                    if follow_up[0] in names:
                        raise ValueError(f"task names must be unique: {follow_up[0]!r} twice")
                    names.append(follow_up[0])
                    held.append(follow_up)
            release()
    finally:
        client.unsubscribe_topic(topic)
    if failures:
        order = {n: i for i, n in enumerate(names)}
        raise TasksFailedError(sorted(failures, key=lambda f: order[f.name]), results)
    return {n: results[n] for n in names}
