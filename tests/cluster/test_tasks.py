"""Tasks on a 2-worker embedded LocalCluster: results and messages by name, a worker
killed mid-task (the task runs again), a task whose workers keep dying and a task
that raises (both reported by name, the others delivered)."""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from server.cluster import Report, TasksFailedError, open_client, run_tasks

pytestmark = pytest.mark.timeout(120)


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    # One worker death allowed per task: the second makes the scheduler give it up.
    with open_client(workers=2, allowed_failures=1) as c:
        yield c


def square(x: int, report: Report) -> int:
    report({"kind": "step", "x": x, "pid": os.getpid()})
    report({"kind": "done", "x": x})
    return x * x


def die_once(marker: str, report: Report) -> int:
    """Kills its own worker on the first attempt (recorded in ``marker``), returns its
    pid on the next."""
    path = Path(marker)
    attempts = path.read_text().split() if path.exists() else []
    path.write_text(" ".join([*attempts, str(os.getpid())]))
    report({"kind": "attempt", "n": len(attempts) + 1})
    if not attempts:
        os.kill(os.getpid(), signal.SIGKILL)
    return os.getpid()


def always_die(report: Report) -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def fail(report: Report) -> None:
    raise ValueError("no such protocol key 'screen.px_per_dg'")


def test_results_by_name_and_every_message_delivered(client: Any) -> None:
    messages: list[dict] = []
    seen: list[str] = []
    out = run_tasks(
        client,
        square,
        [(f"t{i}", (i,)) for i in range(4)],
        messages.append,
        on_result=lambda name, res: seen.append(name),
    )
    assert out == {"t0": 0, "t1": 1, "t2": 4, "t3": 9}
    assert sorted(seen) == ["t0", "t1", "t2", "t3"]
    # Each task's messages arrive, in the order it sent them, before its result.
    for x in range(4):
        kinds = [m["kind"] for m in messages if m["x"] == x]
        assert kinds == ["step", "done"]
    # Both workers are separate processes, not this one.
    assert os.getpid() not in {m["pid"] for m in messages if m["kind"] == "step"}


def test_a_task_whose_worker_is_killed_runs_again(client: Any, tmp_path: Path) -> None:
    marker = tmp_path / "attempts"
    messages: list[dict] = []
    out = run_tasks(client, die_once, [("p1", (str(marker),))], messages.append)
    pids = marker.read_text().split()
    assert len(pids) == 2 and pids[0] != pids[1]  # a second attempt, in another process
    assert out == {"p1": int(pids[1])}
    assert [m["n"] for m in messages][-1] == 2


def test_a_task_whose_workers_keep_dying_is_reported_by_name(client: Any) -> None:
    with pytest.raises(TasksFailedError) as info:
        run_tasks(client, always_die, [("VA07", ())], lambda m: None)
    err = info.value
    assert [f.name for f in err.failures] == ["VA07"] and err.results == {}
    assert "worker died" in err.failures[0].reason
    assert "VA07" in str(err)


def test_a_failing_task_is_reported_and_the_others_delivered(client: Any) -> None:
    tasks = [("a", (2,)), ("b", ())]

    def either(*args: Any) -> Any:
        return square(*args) if len(args) == 2 else fail(*args)

    with pytest.raises(TasksFailedError) as info:
        run_tasks(client, either, tasks, lambda m: None)
    err = info.value
    assert err.results == {"a": 4}
    assert [(f.name, f.reason) for f in err.failures] == [
        ("b", "ValueError: no such protocol key 'screen.px_per_dg'")
    ]


def test_task_names_must_be_unique(client: Any) -> None:
    with pytest.raises(ValueError, match="unique"):
        run_tasks(client, square, [("x", (1,)), ("x", (2,))], lambda m: None)
