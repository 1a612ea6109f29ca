"""The child side of ``EngineProcess``: builds the engine in the engine process, relays
what it publishes through a queue and serves the parent's calls over a pipe.

Runs in a spawned process; the parent side is ``server.runtime.process``.
"""

from __future__ import annotations

import importlib
import logging
import multiprocessing as mp
import os
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeAlias

from server.runtime._calls import EngineCall, StopCall, apply
from server.runtime._loop import try_realtime
from server.runtime.payloads import Payload

if TYPE_CHECKING:
    from multiprocessing.connection import Connection
    from multiprocessing.queues import Queue

    from server.runtime._config import EngineConfig
    from server.runtime.engine import Engine
    from server.runtime.ports import Publisher, Scene

_log = logging.getLogger(__name__)
SCENE_TOPIC = "_scene"  # queue items for the observers' 3D view, not the publisher
# (topic, payload) from the engine to the relay; (None, None) ends the relay
ItemQueue: TypeAlias = "Queue[tuple[str | None, object]]"


def _resolve(path: str) -> Any:
    module, _, name = path.partition(":")
    if not module or not name:
        raise ValueError(f"factory: expected 'module:function', got {path!r}")
    return getattr(importlib.import_module(module), name)


def default_engine(
    config: EngineConfig,
    data_root: Path,
    publisher: Publisher,
    scene: Scene | None,
    **kwargs: Any,  # Engine's keyword seams (controller_factory, trainer, ...)
) -> Engine:
    """The plain Engine on the real clock (no controller factory or trainer wired)."""
    from server.runtime.engine import Engine

    return Engine(config, data_root, publisher, scene=scene, **kwargs)


class _QueuePublisher:
    def __init__(self, q: ItemQueue, topic_prefix: str = "") -> None:
        self.q = q
        self.errors = 0

    def publish(self, topic: str, payload: Payload) -> None:
        try:
            self.q.put_nowait((topic, payload))
        except Exception:
            self.errors += 1


class _QueueScene:
    def __init__(self, q: ItemQueue) -> None:
        self.q = q

    def update(
        self, q_f_rad: float, q_r_rad: float, tau_ext_nm: float, target_rad: float | None
    ) -> None:
        pose = {"q_f_rad": q_f_rad, "q_r_rad": q_r_rad, "tau_ext_nm": tau_ext_nm}
        self.q.put_nowait((SCENE_TOPIC, {**pose, "target_rad": target_rad}))


def _pin(cpus: Sequence[int] | None) -> None:
    """Pin this thread and every thread it starts later to ``cpus`` (warns if refused)."""
    if not cpus:
        return
    try:
        os.sched_setaffinity(0, set(cpus))
    except (AttributeError, OSError, ValueError) as exc:
        _log.warning("could not pin the engine process to CPUs %s: %s", list(cpus), exc)


def record_restart(engine: Engine, info: dict[str, Any]) -> None:
    """Store in the reopened session that the engine was restarted, and why (runs in the
    new engine process through ``EngineProcess.call``)."""
    runner = engine.runner
    if runner is not None:
        runner.session.emit("engine_restarted", runner.session.t_sim_s, info)


def child_main(
    conn: Connection,
    q: ItemQueue,
    factory: str,
    config: EngineConfig,
    data_root: str,
    kw: dict[str, Any],
) -> None:
    """Entry point of the engine process: build, start, serve calls until "stop"."""
    try:
        # The engine may itself start a process (ProcessTrainer); a daemonic process may
        # not. If the web server dies, conn.recv() below ends and the engine stops.
        mp.current_process().daemon = False
        _pin(kw.pop("_cpus", None))
        prio = getattr(config, "realtime_priority", None)
        if prio is not None:
            # Every thread of this process (reader, pump, writer, queue feeder) inherits
            # SCHED_FIFO one below the loop: a helper that holds the GIL is then never
            # descheduled by ordinary processes while the loop waits for it (priority
            # inversion through the GIL, measured as 4-20 ms late wake-ups).
            got = try_realtime(max(1, int(prio) - 1))
            if got.startswith("not granted"):
                _log.warning("engine process helper threads: real-time scheduling %s", got)
        scene = _QueueScene(q) if kw.pop("_with_scene", False) else None
        engine = _resolve(factory)(config, Path(data_root), _QueuePublisher(q), scene, **kw)
        engine.start()
    except Exception:
        conn.send(("error", "RuntimeError", traceback.format_exc()))
        return
    conn.send(("ok", None))
    while True:
        try:
            call: EngineCall = conn.recv()
        except (EOFError, OSError):
            call = StopCall()  # the web server is gone: stop cleanly
        if isinstance(call, StopCall):
            try:
                engine.stop()
            finally:
                q.put((None, None))  # tells the reader thread to end
                conn.send(("ok", None))
            return
        try:
            conn.send(("ok", apply(engine, call)))
        except Exception as exc:
            conn.send(("error", type(exc).__name__, str(exc)))
