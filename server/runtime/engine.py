"""The engine: owns the loop thread, the open session and the command handling.

Thread model (docs/runtime.md):

- the **loop thread** (``LoopRunner``) runs every tick under ``_lock``;
- **callers** (the API's event loop, the CLI, tests) call ``handle``, ``snapshot``,
  ``virtual_input``, ``sessions``, ``store_answers``, ``questionnaire_answered``.
  Slow work (loading a protocol, creating a store, starting a source, building a
  controller or a dataset) runs on the caller's thread *without* ``_lock``; only the
  swap into the live state takes the lock, for microseconds. ``_command_lock``
  serialises commands (and ``store_answers``);
- the **publish pump** threads hand frames and events to the publisher and the scene;
- the **storage writer** thread commits batches; **training** runs in a worker thread.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from server.runtime._act_questionnaire import DeclinedBy
from server.runtime._activity import CommandRefusedError
from server.runtime._clock import Clock, MonotonicClock
from server.runtime._config import EngineConfig
from server.runtime._faults import FaultLog
from server.runtime._gc import GcMonitor
from server.runtime._gc import freeze as gc_freeze
from server.runtime._health import HealthReporter, HealthWindow
from server.runtime._intent import ControllerFactory, default_controller_factory
from server.runtime._lifecycle import close_session, create_session, open_session
from server.runtime._loop import LoopRunner, TickInfo
from server.runtime._pump import PublishPump
from server.runtime._runner import RunnerDeps, SessionRunner
from server.runtime._select import ScenePublisher, select_source, session_dataset
from server.runtime._sources import SourceFactory, make_source
from server.runtime._ticker import Ticker
from server.runtime.commands import Command, CommandResult, Role, is_allowed
from server.runtime.ports import Publisher, Scene, Trainer
from server.storage import Answer, DataRoot

_log = logging.getLogger(__name__)

_STARTS = ("signal_check", "start_calibration", "start_acquisition", "train", "start_block")
_CONTROLS = ("pause", "resume", "abort", "redo_repetition", "ready")
_DECLINES: dict[str, DeclinedBy] = {
    "decline_questionnaire": "participant",
    "skip_questionnaire": "clinician",
}


class Engine:
    """Experiment engine (see module docstring).

    ``config``: an ``EngineConfig`` or any settings-like object whose attributes of the
    same names override the defaults; ``data_root``: a ``DataRoot`` or a path. Seams:
    ``controller_factory(model_json)``, ``trainer`` (``Trainer`` port),
    ``dataset_builder(session)``, ``source_factory(kind, settings, clock_fn, data_dir)``.
    """

    def __init__(
        self,
        config: Any,
        data_root: Any,
        publisher: Publisher,
        clock: Clock | None = None,
        scene: Scene | None = None,
        *,
        controller_factory: ControllerFactory | None = None,
        trainer: Trainer | None = None,
        dataset_builder: Any = None,
        source_factory: SourceFactory | None = None,
    ) -> None:
        self.config = EngineConfig.from_settings(config)
        self.data_root = data_root if isinstance(data_root, DataRoot) else DataRoot(data_root)
        self.clock = clock or MonotonicClock()
        self._lock = threading.RLock()
        self._command_lock = threading.Lock()
        cfg = self.config
        self.pump = PublishPump(publisher, synchronous=cfg.synchronous_publish)
        self.scene_pump = (
            None
            if scene is None
            else PublishPump(ScenePublisher(scene), synchronous=cfg.synchronous_publish)
        )
        self.faults = FaultLog(self._report_fault)
        self._deps = RunnerDeps(
            controller_factory=controller_factory or default_controller_factory,
            trainer=trainer,
            dataset_builder=dataset_builder or session_dataset,
            inline_training=cfg.inline_training,
        )
        self._source_factory = source_factory or make_source
        self.runner: SessionRunner | None = None
        self.ticker = Ticker(
            step_s=cfg.step_s,
            steps_per_tick=cfg.steps_per_tick,
            max_catchup_ticks=cfg.max_catchup_ticks,
            publish_hz=cfg.publish_hz,
            scene_hz=cfg.scene_hz,
            offer_state=self.pump.offer,
            offer_scene=None if self.scene_pump is None else self.scene_pump.offer,
        )
        self.loop = LoopRunner(cfg.tick_hz, self._tick, self.clock, on_error=self._tick_error)
        self.gc = GcMonitor()
        # Tick p99 and missed deadlines of the last minute, published once a second.
        self.health = HealthWindow(self.loop)
        self._health_reporter = HealthReporter(self.health, self.clock.now, self.pump.offer)

    # ----- life cycle -------------------------------------------------------------------

    def start(self) -> None:
        """Start the publish pumps and the loop thread (idempotent)."""
        if self.config.gc_freeze:
            gc_freeze()
        self.gc.install()
        self.pump.start()
        if self.scene_pump is not None:
            self.scene_pump.start()
        self.loop.start(
            switch_interval_s=self.config.switch_interval_s,
            realtime_priority=self.config.realtime_priority,
        )
        self._health_reporter.start()

    def stop(self) -> None:
        """Stop the loop, close the open session (commits everything), stop the pumps."""
        self._health_reporter.stop()
        self.loop.stop()
        with self._command_lock, self._lock:
            runner, self.runner = self.runner, None
            if runner is not None and runner.activity is not None:
                # A clean stop closes the running trial or repetition as aborted (a
                # crash leaves it open: recover() then marks it interrupted).
                try:
                    runner.control("abort", runner.session.t_sim_s)
                except Exception:
                    _log.exception("aborting %s at shutdown", runner.activity.phase)
        if runner is not None:
            close_session(runner)
        self.pump.stop()
        if self.scene_pump is not None:
            self.scene_pump.stop()
        self.gc.remove()

    def run_ticks(self, n: int) -> None:
        """Run ``n`` ticks in the calling thread (fake-clock tests, benchmarks)."""
        self.loop.run(n)

    def run_for(self, seconds: float) -> None:
        """Run ticks for ``seconds`` of loop time in the calling thread."""
        self.loop.run(max(1, round(seconds * self.config.tick_hz)))

    # ----- the tick ---------------------------------------------------------------------

    def _tick(self, info: TickInfo) -> None:
        with self._lock:
            runner = self.runner
            if runner is None:
                return
            self.ticker.tick(runner, info)
            runner.session.last_tick_compute_s = self.clock.now() - info.now_s

    def _tick_error(self, exc: BaseException, info: TickInfo) -> None:
        t = info.now_s if self.runner is None else self.runner.session.time(info.now_s)
        self.faults.record("tick", t, f"{type(exc).__name__}: {exc}")

    def _report_fault(self, event: dict[str, Any]) -> None:
        runner = self.runner
        if runner is None:
            self.pump.offer("events", event)
            return
        body = {k: v for k, v in event.items() if k not in ("kind", "t_s")}
        runner.session.emit("fault", event["t_s"], body)

    def _publish(self, topic: str, payload: dict[str, Any]) -> None:
        self.pump.offer(topic, payload)

    # ----- commands ---------------------------------------------------------------------

    def handle(self, command: Command, role: Role | str) -> CommandResult:
        """Apply ``command`` if ``role`` may send it; never raises (errors are results)."""
        if not is_allowed(role, command.type):
            return CommandResult(ok=False, message=f"role {role!s} may not send {command.type}")
        try:
            with self._command_lock:
                return self._dispatch(command)
        except CommandRefusedError as exc:
            return CommandResult(ok=False, message=str(exc))
        except (ValueError, OSError) as exc:
            return CommandResult(ok=False, message=str(exc))
        except Exception as exc:  # never into the API; logged for the developer
            _log.exception("command %s failed", command.type)
            return CommandResult(ok=False, message=f"internal error: {type(exc).__name__}: {exc}")

    def _now(self) -> float:
        """Session time for a command: the last simulated step (commands run between
        ticks; the state machines must never see time go backwards)."""
        runner = self.runner
        return self.clock.now() if runner is None else runner.session.t_sim_s

    def _current(self, command: Command) -> SessionRunner:
        runner = self.runner
        if runner is None:
            raise CommandRefusedError("no session is open")
        if command.session_id is not None and command.session_id != runner.session.session_id:
            open_id = runner.session.session_id
            raise CommandRefusedError(
                f"session {command.session_id} is not the open session ({open_id})"
            )
        return runner

    def _dispatch(self, cmd: Command) -> CommandResult:
        kind = cmd.type
        if kind in ("create_session", "open_session"):
            return self._swap_session(cmd)
        runner = self._current(cmd)
        if kind == "select_source":
            return self._select_source(runner, cmd)
        if kind in _STARTS or kind == "next_step":
            args = {k: getattr(cmd, k) for k in ("method", "index") if hasattr(cmd, k)}
            with self._lock:  # a dataset read from the store must see every sample
                runner.session.flush_rows()
            activity = runner.prepare(kind, **args)  # slow parts, no lock
            with self._lock:
                runner.begin(activity, self._now())
            return CommandResult(ok=True, message=f"{activity.phase} started", data=self._brief())
        if kind in _CONTROLS:
            with self._lock:
                runner.control(kind, self._now())
            return CommandResult(ok=True, message=kind, data=self._brief())
        if kind in _DECLINES:
            at_utc = datetime.now(UTC).isoformat(timespec="microseconds")
            with self._lock:
                runner.questionnaire_declined(
                    self._now(), by=_DECLINES[kind], at_utc=at_utc, ref=cmd.questionnaire_id,
                    block_index=cmd.block_index, occasion=cmd.occasion, reason=cmd.reason,
                )  # fmt: skip
            outcome = "declined" if kind == "decline_questionnaire" else "skipped"
            return CommandResult(ok=True, message=f"questionnaire {outcome}", data=self._brief())
        raise CommandRefusedError(f"unknown command {kind}")

    def _brief(self) -> dict[str, Any]:
        runner = self.runner
        if runner is None:
            return {"phase": "idle"}
        return {"session_id": runner.session.session_id, "phase": runner.phase}

    def _swap_session(self, cmd: Command) -> CommandResult:
        old = self.runner
        if old is not None and old.activity is not None:
            raise CommandRefusedError(
                f"{old.activity.phase} is running in the open session; abort it"
            )
        cfg = self.config
        common = {
            "clock_t0_s": self.clock.now(),
            "publish": self._publish,
            "faults": self.faults,
            "deps": self._deps,
        }
        if cmd.type == "create_session":
            runner = create_session(
                self.data_root, cfg.protocols_dir, cmd.participant_code, cmd.protocol,
                runtime_meta=cfg.describe(), **common,
            )  # fmt: skip
        else:
            if old is not None and old.session.session_id == cmd.session_id:
                return CommandResult(ok=True, message="already open", data=self._brief())
            runner = open_session(self.data_root, cmd.session_id, **common)
        with self._lock:
            self.runner = runner
            self.ticker.reset()
        if old is not None:
            close_session(old)
        if self.loop.running and self.config.gc_freeze:
            gc_freeze()  # the new session's objects (protocol, store, plan) are long-lived
        runner._session_changed(runner.session.time(self.clock.now()))
        return CommandResult(
            ok=True, message=f"session {runner.session.session_id} open", data=self._brief()
        )

    def _select_source(self, runner: SessionRunner, cmd: Any) -> CommandResult:
        t = select_source(self, runner, cmd)
        runner._session_changed(t)
        return CommandResult(ok=True, message=f"source {cmd.kind} connected", data=self._brief())

    # ----- other entry points -----------------------------------------------------------

    def virtual_input(self, session_id: str, msg: Any) -> bool:
        """Feed a keyboard/mouse message to the open session's source (``update(msg)``).

        Returns False if it was dropped as stale; raises ValueError for a malformed
        message, or when ``session_id`` is not open or its source takes no input.
        """
        with self._lock:
            runner = self.runner
            if runner is None or runner.session.session_id != session_id:
                raise ValueError(f"session {session_id!r} is not open")
            fe = runner.session.frontend
            update = getattr(fe.source, "update", None) if fe is not None else None
            if update is None:
                raise ValueError("the session's source takes no keyboard/mouse input")
            with fe.source_lock:
                return bool(update(msg))

    def store_answers(self, session_id: str, answers: Sequence[Answer]) -> int:
        """Durably store one questionnaire submission of ``session_id``; returns the
        number of items stored (all of them or, on any error, none).

        Blocks until the answers are committed. The open session's answers go through
        its own writer (the engine owns that session's only writer: a second one would
        interleave its transactions); any other session gets a short-lived writer.
        Serialised with the commands, so the session cannot be closed meanwhile.
        Raises ``DuplicateAnswerError`` (a ``ValueError``) if an item of this
        questionnaire, block and occasion was already stored; ``OSError`` from storage.
        This only stores: ``questionnaire_answered`` then lets the protocol continue.
        """
        with self._command_lock:
            runner = self.runner
            if runner is not None and runner.session.session_id == session_id:
                return int(runner.session.writer.append_answers(answers, wait=True).result())
            store = self.data_root.open_session(session_id)
            with store.writer() as writer:
                return int(writer.append_answers(answers, wait=True).result())

    def questionnaire_answered(
        self, session_id: str, questionnaire: str, occasion: int | None = None
    ) -> CommandResult:
        """The API stored a questionnaire's answers: let the runner continue."""
        try:
            with self._lock:
                runner = self.runner
                if runner is None or runner.session.session_id != session_id:
                    raise CommandRefusedError(f"session {session_id!r} is not open")
                runner.questionnaire_answered(self._now(), questionnaire, occasion)
            return CommandResult(ok=True, message="questionnaire recorded", data=self._brief())
        except CommandRefusedError as exc:
            return CommandResult(ok=False, message=str(exc))

    def snapshot(self, session_id: str | None = None) -> dict[str, Any]:
        """Full state for a (re)connecting client (JSON-ready)."""
        with self._lock:
            runner = self.runner
            loop = self.loop.stats().as_dict()
            if runner is None or (
                session_id is not None and runner.session.session_id != session_id
            ):
                return {
                    "open": False, "session_id": session_id, "phase": "idle", "loop": loop,
                    "health": self.health.latest,
                }  # fmt: skip
            s = runner.session
            rp = s.resume_point
            return {
                "open": True,
                "session_id": s.session_id,
                "session": {**s.describe(), **runner.describe()},
                **runner.describe(),
                "progress": s.last_progress,
                "progress_by_kind": dict(s.progress),
                "state": self.ticker.last_frame,
                "recent_events": list(s.recent_events),
                "faults": self.faults.counts(),
                "loop": loop,
                "health": self.health.latest,
                "publish": self.pump.counters(),
                "samples_written": dict(s.samples_written),
                "resume_point": None if rp is None else {
                    "block_index": rp.block_index, "trial_index": rp.trial_index,
                    "clean_shutdown": rp.clean_shutdown,
                },
            }  # fmt: skip

    def sessions(self) -> list[dict[str, Any]]:
        """Every session under the data root, the open one marked with its phase."""
        runner = self.runner
        open_id = None if runner is None else runner.session.session_id
        out = []
        for info in self.data_root.list_sessions():
            out.append(
                {
                    "session_id": info.session_id,
                    "participant_code": info.participant_code,
                    "created_utc": info.created_utc,
                    "open": info.session_id == open_id,
                    "phase": runner.phase if info.session_id == open_id and runner else None,
                }
            )
        return out

    def stats(self) -> dict[str, Any]:
        """Loop timing, publisher counters, fault counts (for the dashboard and benchmarks)."""
        return {
            "loop": self.loop.stats().as_dict(),
            "publish": self.pump.counters(),
            "faults": self.faults.counts(),
            "gc": self.gc.summary(),
            "health": self.health.latest,
        }

    @property
    def protocols_dir(self) -> Path:
        return self.config.protocols_dir
