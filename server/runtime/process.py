"""The engine in a child process: the loop shares no GIL with the web server.

``EngineProcess`` has the public API of ``Engine`` (``start``, ``stop``, ``handle``,
``snapshot``, ``virtual_input``, ``sessions``, ``store_answers``,
``questionnaire_answered``, ``stats``) and runs a real ``Engine`` in a process of
its own (``spawn``), built there by an importable factory ``"module:function"``
called as ``factory(config, data_root, publisher, scene, **factory_kwargs)`` (default
``default_engine``; the app passes its own to wire the controller factory and the
trainer). Calls go over a pipe (one at a time, a few hundred µs); published items
come back over a ``multiprocessing.Queue`` whose feeder thread pickles them in the
child, and a reader thread in this process hands them to the publisher (and the
``"_scene"`` items to the scene). A slow publisher therefore delays neither the loop
(another process) nor the child's pump (``Queue.put`` never blocks).

Why: with the web server in the same interpreter, the loop waits for the GIL
whenever a web thread holds it (websocket encoding for 20 observers, snapshots):
measured, tick compute p99 2.8-3.9 ms and missed deadlines in-process, against the
1 ms budget (benchmarks/RESULTS.md).
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import threading
from collections.abc import Mapping, Sequence
from multiprocessing.connection import wait as wait_for_objects
from pathlib import Path
from typing import Any

import msgspec

from server.acquisition.keyboard import VirtualEmgInput
from server.runtime._calls import (
    EngineCall,
    HandleCall,
    QuestionnaireAnsweredCall,
    SessionsCall,
    SnapshotCall,
    StatsCall,
    StopCall,
    StoreAnswersCall,
    ToolCall,
    VirtualInputCall,
)
from server.runtime._clock import Clock
from server.runtime._config import EngineConfig
from server.runtime._engine_child import SCENE_TOPIC, child_main, default_engine
from server.runtime._process_death import death_fault, death_record, down_health, how_it_ended
from server.runtime._process_relay import relay
from server.runtime._process_reply import EngineProcessError, read_reply
from server.runtime.commands import Command, CommandResult, Role, is_allowed, parse_command
from server.runtime.payloads import EngineHealth, EngineStats, Payload, Snapshot
from server.runtime.ports import Publisher, Scene, SessionSummary
from server.storage import Answer, DataRoot

_log = logging.getLogger(__name__)
_START_TIMEOUT_S = 120.0

__all__ = ["EngineProcess", "EngineProcessError", "default_engine"]


class EngineProcess:
    """``Engine`` in a child process (see the module docstring)."""

    def __init__(
        self,
        config: object,
        data_root: DataRoot | Path | str,
        publisher: Publisher,
        clock: Clock | None = None,
        scene: Scene | None = None,
        *,
        factory: str = "server.runtime.process:default_engine",
        factory_kwargs: dict[str, Any] | None = None,
        cpus: Sequence[int] | None = None,
    ) -> None:
        if clock is not None:
            raise ValueError("clock: the engine process always runs on the real clock")
        self.config = EngineConfig.from_settings(config)
        root = data_root.path if isinstance(data_root, DataRoot) else Path(data_root)
        self.data_root_path = root.resolve()
        self.publisher = publisher
        self.scene = scene
        self.factory = factory
        self.factory_kwargs = dict(factory_kwargs or {})
        self.cpus = None if cpus is None else tuple(int(c) for c in cpus)
        self._ctx = mp.get_context("spawn")
        self._lock = threading.Lock()
        self._restart_lock = threading.Lock()
        self._proc: Any = None
        self._conn: Any = None
        self._queue: Any = None
        self._reader: threading.Thread | None = None
        self._watcher: threading.Thread | None = None
        # Each started process is a generation; the relay and the watcher of an older
        # one end by themselves (a killed child may leave its queue half written).
        self._gen = 0
        self._stopping = False
        self.death: dict[str, Any] | None = None  # how the last process died, if it did
        self.open_session_id: str | None = None  # the session to reopen after a death
        self.deaths = 0
        self.restarts = 0
        self.relayed = 0
        self.relay_errors = 0
        self.relay_coalesced = 0  # older state frames skipped by a relay that fell behind

    # ----- life cycle -------------------------------------------------------------------

    def start(self) -> None:
        """Spawn the engine process and wait until its loop runs (idempotent)."""
        if self._proc is not None and self._proc.is_alive():
            return
        self._stopping = False
        self._gen += 1
        gen = self._gen
        parent, child = self._ctx.Pipe()
        q = self._ctx.Queue()
        kw = {**self.factory_kwargs, "_with_scene": self.scene is not None, "_cpus": self.cpus}
        proc = self._ctx.Process(
            target=child_main,
            args=(child, q, self.factory, self.config, str(self.data_root_path), kw),
            name="impedance-engine",
            daemon=True,  # the child clears its own flag (see child_main)
        )
        proc.start()
        child.close()  # only the child holds its end: a dead child is an EOF here
        self._proc, self._conn, self._queue = proc, parent, q
        self.death = None
        self._reader = threading.Thread(
            target=self._relay, args=(gen, q), name="engine-relay", daemon=True
        )
        self._reader.start()
        try:
            read_reply(parent, timeout_s=_START_TIMEOUT_S)
        except EngineProcessError:
            self._stopping = True
            proc.kill()
            proc.join(5.0)
            raise
        self._watcher = threading.Thread(
            target=self._watch, args=(gen, proc), name="engine-watch", daemon=True
        )
        self._watcher.start()

    def stop(self) -> None:
        """Stop the engine (it closes the open session) and wait for the process."""
        if self._proc is None:
            return
        self._stopping = True
        try:
            if self._proc.is_alive():
                self._call(StopCall())
        except EngineProcessError:
            pass
        self._proc.join(10.0)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(5.0)
        self._gen += 1  # ends the relay even if the child never said goodbye
        for th in (self._reader, self._watcher):
            if th is not None and th is not threading.current_thread():
                th.join(5.0)
        self._proc = self._conn = self._reader = self._watcher = None

    @property
    def running(self) -> bool:
        return self._proc is not None and self._proc.is_alive()

    @property
    def pid(self) -> int | None:
        """The engine process's id (None before the first start)."""
        return None if self._proc is None else self._proc.pid

    def _relay(self, gen: int, q: Any) -> None:
        relay(q, lambda: gen == self._gen, self._relay_one, self._count_coalesced)

    def _count_coalesced(self) -> None:
        self.relay_coalesced += 1

    def _relay_one(self, topic: str, payload: Any) -> None:
        try:
            if topic == SCENE_TOPIC:
                if self.scene is not None:
                    self.scene.update(**payload)
            else:
                if topic == "health" and isinstance(payload, EngineHealth):
                    payload = msgspec.structs.replace(payload, **self._process_facts())
                self.publisher.publish(topic, payload)
            self.relayed += 1
        except Exception:
            self.relay_errors += 1

    # ----- death and restart ------------------------------------------------------------

    def _process_facts(self) -> dict[str, Any]:
        return {"engine_mode": "process", "pid": self.pid, "restarts": self.restarts}

    def _watch(self, gen: int, proc: Any) -> None:
        """Wait for the process to end; an end nobody asked for is reported at once."""
        wait_for_objects([proc.sentinel])
        proc.join(5.0)  # reaps it, so exitcode is known
        if self._stopping or gen != self._gen:
            return
        self.deaths += 1
        self.death = death_record(proc.pid, proc.exitcode, self.open_session_id)
        _log.error(
            "%s; stored data are kept, restart the engine from the dashboard",
            how_it_ended(proc.exitcode),
        )
        fault = death_fault(self.death, self.deaths)
        health = self.down_health()
        payloads: tuple[tuple[str, Payload], ...] = (("events", fault), ("health", health))
        for topic, payload in payloads:
            try:
                self.publisher.publish(topic, payload)
            except Exception:
                self.relay_errors += 1

    def down_health(self) -> EngineHealth:
        """The ``health`` payload while the engine process is not running."""
        return down_health(self.death, self.cpus, self.restarts)

    def restart(self) -> CommandResult:
        """Start a new engine process and reopen the session that was open (after a death,
        or to replace a running engine: that one is stopped cleanly first). The reopened
        session records an ``engine_restarted`` event with the cause."""
        with self._restart_lock:
            death, sid = self.death, self.open_session_id
            if self.running:
                self.stop()
            try:
                self.start()
            except EngineProcessError as exc:
                return CommandResult(ok=False, message=f"the engine did not start: {exc}")
            self.restarts += 1
            if sid is None:
                return CommandResult(ok=True, message="engine restarted; no session was open")
            res = self.handle(
                parse_command({"type": "open_session", "session_id": sid}), Role.CLINICIAN
            )
            if not res.ok:
                return CommandResult(
                    ok=False, message=f"engine restarted; session {sid}: {res.message}"
                )
            cause = "restart requested" if death is None else death["message"]
            self.call(
                "server.runtime._engine_child:record_restart",
                {"cause": cause, "exitcode": None if death is None else death["exitcode"]},
            )
            return CommandResult(
                ok=True, message=f"engine restarted; session {sid} reopened", data=res.data
            )

    # ----- calls ------------------------------------------------------------------------

    def _call(self, call: EngineCall) -> Any:
        with self._lock:
            if self._proc is None or not self._proc.is_alive() or self._conn is None:
                raise EngineProcessError("the engine process is not running")
            try:
                self._conn.send(call)
            except (OSError, ValueError) as exc:
                raise EngineProcessError(f"the engine process is gone: {exc}") from None
            return read_reply(self._conn)

    def handle(self, command: Command, role: Role | str) -> CommandResult:
        if not is_allowed(role, command.type):  # refused here, without a round trip
            return CommandResult(ok=False, message=f"role {role!s} may not send {command.type}")
        try:
            out = self._call(HandleCall(command, Role(role)))
        except (EngineProcessError, ValueError, OSError) as exc:
            return CommandResult(ok=False, message=str(exc))
        if not isinstance(out, CommandResult):
            return CommandResult(ok=False, message=f"the engine answered {type(out).__name__}")
        result = out
        sid = result.data.get("session_id") if result.ok and result.data else None
        if isinstance(sid, str):
            self.open_session_id = sid
        return result

    def snapshot(self, session_id: str | None = None) -> Snapshot:
        """The engine's snapshot; while the process is down, an idle one whose
        ``health`` says so (the dashboard keeps working and offers the restart)."""
        down = Snapshot(open=False, session_id=session_id, phase="idle", health=self.down_health())
        if not self.running:
            return down
        try:
            snap = self._call(SnapshotCall(session_id))
        except EngineProcessError:  # died during the call: the watcher reports it
            return down
        if not isinstance(snap, Snapshot):
            raise EngineProcessError(f"snapshot: got {type(snap).__name__}")
        if snap.health is not None:
            health = msgspec.structs.replace(snap.health, **self._process_facts())
            snap = msgspec.structs.replace(snap, health=health)
        return snap

    def sessions(self) -> list[SessionSummary]:
        """Every session under the data root; read here while the process is down."""
        if not self.running:
            return [
                SessionSummary(
                    session_id=info.session_id,
                    participant_code=info.participant_code,
                    created_utc=info.created_utc,
                )
                for info in DataRoot(self.data_root_path).list_sessions()
            ]
        return [SessionSummary.model_validate(s) for s in self._call(SessionsCall())]

    def virtual_input(
        self, session_id: str, msg: VirtualEmgInput | Mapping[str, object] | str | bytes
    ) -> bool:
        data = msg.model_dump() if isinstance(msg, VirtualEmgInput) else msg
        if isinstance(data, Mapping):
            data = dict(data)
        return bool(self._call(VirtualInputCall(session_id, data)))

    def store_answers(self, session_id: str, answers: Sequence[Answer]) -> int:
        """``Engine.store_answers`` in the engine process (its writer owns the open
        session); ``DuplicateAnswerError`` and ``OSError`` come back as themselves."""
        return int(self._call(StoreAnswersCall(session_id, tuple(answers))))

    def questionnaire_answered(
        self, session_id: str, questionnaire: str, occasion: int | None = None
    ) -> CommandResult:
        try:
            out = self._call(QuestionnaireAnsweredCall(session_id, questionnaire, occasion))
        except EngineProcessError as exc:
            return CommandResult(ok=False, message=str(exc))
        return out if isinstance(out, CommandResult) else CommandResult(**out)

    def stats(self) -> EngineStats:
        """The engine's statistics with this relay's counters (only those, and the
        health saying why, while the process is down)."""
        out = EngineStats(health=self.down_health())
        if self.running:
            out = self._call(StatsCall())
            if not isinstance(out, EngineStats):
                raise EngineProcessError(f"stats: got {type(out).__name__}")
            if out.health is not None:
                health = msgspec.structs.replace(out.health, **self._process_facts())
                out = msgspec.structs.replace(out, health=health)
        return msgspec.structs.replace(
            out, relayed=self.relayed, relay_errors=self.relay_errors,
            relay_coalesced=self.relay_coalesced, deaths=self.deaths,
        )  # fmt: skip

    def call(self, func: str, *args: Any) -> Any:
        """Run ``func(engine, *args)`` in the engine process (``"module:function"``; the
        module must be importable there). For tools such as the benchmark."""
        return self._call(ToolCall(func, args))
