"""EngineProcess: the engine in a child process behind the Engine's API."""

from __future__ import annotations

import os
import select
import signal
import threading
from pathlib import Path
from typing import Any

import pytest

from server.api import Hub
from server.runtime import EngineProcess, QuestionnaireClosedError, Role, parse_command
from server.storage import Answer, DataRoot, DuplicateAnswerError
from tests.runtime.conftest import PROTOCOLS


class _Pub:
    def __init__(self) -> None:
        self.frame = threading.Event()
        self.topics: set[str] = set()

    def publish(self, topic: str, payload: dict) -> None:
        self.topics.add(topic)
        if topic == "state" and payload.get("emg_rms"):
            self.frame.set()


@pytest.mark.slow
def test_engine_process_round_trip(tmp_path: Path) -> None:
    pub = _Pub()
    ep = EngineProcess({"protocols_dir": str(PROTOCOLS)}, tmp_path / "data", pub)
    ep.start()
    try:
        create = {"type": "create_session", "participant_code": "P1", "protocol": "demo.toml"}
        res = ep.handle(parse_command(create), Role.CLINICIAN)
        assert res.ok, res.message
        sid = res.data["session_id"]
        res = ep.handle(
            parse_command({"type": "select_source", "kind": "keyboard"}), Role.CLINICIAN
        )
        assert res.ok and res.data["phase"] == "ready"
        assert pub.frame.wait(20.0)  # frames cross the process boundary to our publisher
        assert {"state", "events", "session"} <= pub.topics
        msg = {"type": "virtual_emg", "wrist": 0.5, "cocontraction": 0.0, "seq": 1}
        assert ep.virtual_input(sid, msg) is True
        with pytest.raises(ValueError, match="wrist"):
            ep.virtual_input(sid, {**msg, "wrist": 5.0, "seq": 2})
        refused = ep.handle(parse_command({"type": "pause"}), Role.OBSERVER)
        assert not refused.ok and "may not send" in refused.message
        assert ep.snapshot(sid)["session_id"] == sid
        # Answers go through the engine process's writer; a duplicate comes back as such.
        answers = [
            Answer("paper", 0, f"Q{i}", "x", i, "2025-01-01T10:00:00+00:00",
                   "2025-01-01T10:01:00+00:00")
            for i in range(2)
        ]  # fmt: skip
        # No form is open in the open session: refused, and the refusal crosses the
        # process boundary as itself (nothing stored).
        with pytest.raises(QuestionnaireClosedError):
            ep.store_answers(sid, answers)
        other = ep.handle(parse_command({**create, "participant_code": "P2"}), Role.CLINICIAN)
        assert other.ok, other.message  # sid is closed now: a short-lived writer stores
        assert ep.store_answers(sid, answers) == 2
        with pytest.raises(DuplicateAnswerError):
            ep.store_answers(sid, answers)
        assert sid in [s.session_id for s in ep.sessions()]
        assert ep.stats()["loop"]["ticks"] > 0
    finally:
        ep.stop()
    assert not ep.running
    stored = DataRoot(tmp_path / "data").open_session(sid).answers()
    assert [a.item_id for a in stored] == ["Q0", "Q1"]
    res = ep.handle(parse_command({"type": "pause"}), Role.CLINICIAN)
    assert not res.ok and "not running" in res.message


class _Watch:
    """Records what the engine process publishes; events to wait on (no sleeping)."""

    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.frames = 0
        self.events: list[Any] = []
        self.health: list[Any] = []
        self.hub = Hub()  # the web server's publisher must accept every item relayed

    def publish(self, topic: str, payload: Any) -> None:
        self.hub.publish(topic, payload)
        with self.cond:
            if topic == "state":
                self.frames += 1
            elif topic == "events":
                self.events.append(payload)
            elif topic == "health":
                self.health.append(payload)
            self.cond.notify_all()

    def wait(self, predicate: Any, timeout_s: float = 60.0) -> bool:
        with self.cond:
            return self.cond.wait_for(predicate, timeout_s)


def _rows(root: Path, sid: str) -> dict[str, Any]:
    store = DataRoot(root).open_session(sid)
    return {
        "emg": store.stream_rows("emg"),
        "state": store.stream_rows("state"),
        "events": [(e.kind, e.t_s) for e in store.events()],
        "integrity": store.integrity_check(),
    }


@pytest.mark.slow
def test_killed_engine_process_is_reported_and_a_new_one_reopens_the_session(
    tmp_path: Path,
) -> None:
    root = tmp_path / "data"
    pub = _Watch()
    ep = EngineProcess({"protocols_dir": str(PROTOCOLS)}, root, pub)
    ep.start()
    try:
        create = {"type": "create_session", "participant_code": "P1", "protocol": "demo.toml"}
        sid = ep.handle(parse_command(create), Role.CLINICIAN).data["session_id"]
        source = ep.handle(
            parse_command({"type": "select_source", "kind": "keyboard"}), "clinician"
        )
        assert source.ok, source.message
        # The engine publishes its health once a second, with the process's facts added.
        assert pub.wait(lambda: any(h["state"] == "running" for h in pub.health))
        assert pub.health[-1]["engine_mode"] == "process" and pub.health[-1]["pid"] == ep.pid
        # Samples are committed every 50 ms: wait (on frames) until some are on disk.
        assert pub.wait(lambda: pub.frames > 0 and _rows(root, sid)["emg"] > 0)
        before = _rows(root, sid)
        assert {"session_created", "source_selected"} <= {k for k, _ in before["events"]}
        pid = ep.pid
        assert pid is not None
        pidfd = os.pidfd_open(pid)
        try:
            os.kill(pid, signal.SIGKILL)
            ready, _, _ = select.select([pidfd], [], [], 30.0)  # readable once it has died
            assert ready == [pidfd]
        finally:
            os.close(pidfd)
        # Reported: a fault event and the health indicator; the API keeps answering.
        assert pub.wait(lambda: any(h["state"] == "down" for h in pub.health), 30.0)
        down = pub.health[-1]
        assert down["level"] == "bad" and down["can_restart"] is True
        assert "SIGKILL" in down["message"] and down["exitcode"] == -signal.SIGKILL
        faults = [e for e in pub.events if e.get("kind") == "fault" and e["fault"] == "engine"]
        assert len(faults) == 1 and faults[0]["session_id"] == sid
        assert "SIGKILL" in faults[0]["message"]
        snap = ep.snapshot()
        assert snap["open"] is False and snap["health"]["state"] == "down"
        assert [s.session_id for s in ep.sessions()] == [sid]  # read from disk meanwhile
        refused = ep.handle(parse_command({"type": "pause"}), Role.CLINICIAN)
        assert not refused.ok and "not running" in refused.message
        # Every row committed before the kill is still there, unchanged.
        after = _rows(root, sid)
        assert after["integrity"] == "ok"
        assert after["emg"] >= before["emg"] > 0 and after["state"] >= before["state"]
        assert after["events"][: len(before["events"])] == before["events"]
        # A new engine reopens the session and records why.
        res = ep.restart()
        assert res.ok, res.message
        assert "reopened" in res.message and res.data["session_id"] == sid
        assert ep.pid != pid and ep.running and ep.restarts == 1
        snap = ep.snapshot(sid)
        assert snap["open"] is True and snap["session_id"] == sid
        new_pid = ep.pid
        assert pub.wait(lambda: any(h.get("pid") == new_pid for h in pub.health))
    finally:
        ep.stop()
    assert pub.hub.unknown_topics == 0  # typed payloads the hub fans out, death reports too
    store = DataRoot(root).open_session(sid)
    kinds = [e.kind for e in store.events()]
    assert "session_resumed" in kinds
    (restarted,) = store.events("engine_restarted")
    assert "SIGKILL" in restarted.payload["cause"]
    assert restarted.payload["exitcode"] == -signal.SIGKILL
    assert store.stream_rows("emg") >= before["emg"]
