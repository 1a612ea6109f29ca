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


def pid_of(x: int, report: Report) -> tuple[int, int]:
    return x, os.getpid()


def test_follow_up_tasks_run_after_theirs_and_are_reported_by_name(client: Any) -> None:
    seen: list[str] = []

    def then(name: str, res: Any) -> list[tuple[str, Any, tuple]]:
        if name.startswith("m-"):
            return []  # follow-ups have none of their own
        fn = fail if res == 9 else pid_of
        return [(f"m-{name}", fn, () if res == 9 else (res,))]

    with pytest.raises(TasksFailedError) as info:
        run_tasks(
            client,
            square,
            [(f"t{i}", (i,)) for i in range(4)],
            lambda m: None,
            on_result=lambda name, res: seen.append(name),
            then=then,
        )
    err = info.value
    # Every follow-up ran on a worker with its task's result, after that task.
    assert {n: r[0] for n, r in err.results.items() if n.startswith("m-")} == {
        "m-t0": 0,
        "m-t1": 1,
        "m-t2": 4,
    }
    assert all(seen.index(f"m-t{i}") > seen.index(f"t{i}") for i in range(3))
    assert os.getpid() not in {r[1] for n, r in err.results.items() if n.startswith("m-")}
    # The failing follow-up is named; its first task delivered.
    assert err.results["t3"] == 9
    assert [f.name for f in err.failures] == ["m-t3"]


def participant_killed_once(spec: Any, cfg: Any, marker: str, report: Report) -> Any:
    """The demo's participant task, whose worker is SIGKILLed after the first trial of
    its second block on the first attempt (``marker`` records that it happened)."""
    from server.demo._run import participant_task

    path = Path(marker)

    def watch(msg: dict) -> None:
        report(msg)
        if msg.get("kind") == "trial" and msg.get("block_index") == 1 and not path.exists():
            path.write_text(str(os.getpid()))
            os.kill(os.getpid(), signal.SIGKILL)

    return participant_task(spec, cfg, watch)


@pytest.mark.slow
@pytest.mark.timeout(600)  # a hang guard: a whole (tiny) participant on a loaded machine
def test_a_participant_whose_worker_is_killed_continues_its_session(
    client: Any, tmp_path: Path
) -> None:
    # A real (tiny) participant of the demo: 4 trials per block, 2 s timeout, 0.5 s
    # dwell and calibration; the rerun after the kill must continue the same session.
    from server.demo import DemoConfig, DemoPaths, participant_specs
    from server.demo._run import prepare_demo
    from server.storage import DataRoot

    cfg = DemoConfig(
        out=tmp_path / "demo",
        participants=1,
        amputee=False,
        trials_per_block=4,
        evaluations=10,
        b_max_iter=10,
        task={"timeout_s": 2.0, "dwell_s": 0.5, "rest_s": 0.3, "rest_max_s": 1.0},
        acquisition={"fe_repetitions": 2, "urd_repetitions": 1, "move_s": 3.0, "hold_s": 0.5},
        overrides={"calibration.contraction_s": 0.5, "calibration.rest_s": 0.5},
        workers=2,
    )
    prepare_demo(cfg, DemoPaths(cfg.out))
    (spec,) = participant_specs(cfg)
    marker = tmp_path / "killed"
    messages: list[dict] = []
    out = run_tasks(
        client, participant_killed_once, [("VA01", (spec, cfg, str(marker)))], messages.append
    )
    assert marker.exists()  # the first attempt was killed
    outcome = out["VA01"]
    sessions = [m for m in messages if m["kind"] == "session"]
    assert [m["resumed"] for m in sessions] == [False, True]
    assert outcome.resumed and outcome.session_id == sessions[0]["session_id"]
    store = DataRoot(cfg.out, create=False).open_session(outcome.session_id)
    assert store.integrity_check() == "ok"
    trials = store.trials()
    done = [(t.block_index, t.trial_index) for t in trials if t.outcome in ("success", "timeout")]
    assert sorted(done) == sorted({(b, i) for b in range(4) for i in range(4)})
    assert {t.outcome for t in trials} <= {"success", "timeout", "interrupted"}
    assert outcome.trials == 16
