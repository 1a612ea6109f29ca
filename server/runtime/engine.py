"""The engine: owns the loop thread, the open session and the command handling
(``_command_handler``: role check, refusals, session swaps).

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

import contextlib
import logging
import threading
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from server.acquisition.keyboard import VirtualEmgInput
from server.runtime._act_training import DatasetBuilder
from server.runtime._allowed import AllowedCommand
from server.runtime._answers import UnstoredAnswers, store_submission
from server.runtime._clock import Clock, MonotonicClock
from server.runtime._command_handler import CommandHandler, CommandSeam
from server.runtime._config import EngineConfig
from server.runtime._faults import FaultLog
from server.runtime._gc import GcMonitor
from server.runtime._gc import freeze as gc_freeze
from server.runtime._health import HealthReporter, HealthWindow
from server.runtime._intent import ControllerFactory, default_controller_factory
from server.runtime._lifecycle import close_session
from server.runtime._loop import LoopRunner, TickInfo
from server.runtime._payload_health import loop_info
from server.runtime._pump import PublishPump
from server.runtime._report import Reporter
from server.runtime._runner import RunnerDeps, SessionRunner
from server.runtime._select import ScenePublisher, SourceContext, session_dataset
from server.runtime._snapshot import closed_snapshot, open_snapshot, session_summaries
from server.runtime._sources import SourceFactory, make_source
from server.runtime._ticker import Ticker
from server.runtime._virtual_input import feed_virtual_input
from server.runtime.commands import Command, CommandResult, Role
from server.runtime.payloads import EngineHealth, EngineStats, Payload, Snapshot, make_event
from server.runtime.ports import Publisher, Scene, SessionSummary, Trainer
from server.storage import Answer, DataRoot

_log = logging.getLogger(__name__)


class Engine:
    """Experiment engine (see module docstring).

    ``config``: an ``EngineConfig`` or any settings-like object whose attributes of the
    same names override the defaults; ``data_root``: a ``DataRoot`` or a path. Seams:
    ``controller_factory(model_json)``, ``trainer`` (``Trainer`` port),
    ``dataset_builder(session)``, ``source_factory(kind, settings, clock_fn, data_dir)``;
    ``external_dataset``: the builder brings its own training data (the demo's), so
    training is allowed without an acquisition step.
    """

    def __init__(
        self,
        config: object,
        data_root: DataRoot | Path | str,
        publisher: Publisher,
        clock: Clock | None = None,
        scene: Scene | None = None,
        *,
        controller_factory: ControllerFactory | None = None,
        trainer: Trainer | None = None,
        dataset_builder: DatasetBuilder | None = None,
        external_dataset: bool = False,
        source_factory: SourceFactory | None = None,
        reporter: Reporter | None = None,
    ) -> None:
        self.config = EngineConfig.from_settings(config)
        self.data_root = data_root if isinstance(data_root, DataRoot) else DataRoot(data_root)
        self.clock = clock or MonotonicClock()
        self._lock = threading.RLock()
        self._command_lock = threading.Lock()
        cfg = self.config
        self.pump: PublishPump[Payload] = PublishPump(
            publisher, synchronous=cfg.synchronous_publish
        )
        self.scene_pump = (
            None
            if scene is None
            else PublishPump(ScenePublisher(scene), synchronous=cfg.synchronous_publish)
        )
        self.faults = FaultLog(self._report_fault)
        # Questionnaire answers a storage failure kept in memory (server.runtime._answers).
        self.unstored = UnstoredAnswers()
        deps = RunnerDeps(
            controller_factory=controller_factory or default_controller_factory,
            trainer=trainer,
            dataset_builder=dataset_builder or session_dataset,
            external_dataset=external_dataset,
            inline_training=cfg.inline_training,
            reporter=reporter,
            flush_s=cfg.flush_s,
            records_wake=cfg.records_wake,
            write_mode=cfg.write_mode,
        )
        sources = SourceContext(
            factory=source_factory or make_source,
            clock=self.clock,
            config=self.config,
            data_dir=self.data_root.path,
            lock=self._lock,
        )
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
        # Bound once: Engine._tick reads the clock every tick (the engine's clock never changes).
        self._clock_now = self.clock.now
        self.loop = LoopRunner(cfg.tick_hz, self._tick, self.clock, on_error=self._tick_error)
        self.gc = GcMonitor()
        # Tick p99 and missed deadlines of the last minute, published once a second.
        self.health = HealthWindow(self.loop)
        self._health_reporter = HealthReporter(self.health, self.clock.now, self._offer_health)
        self._commands = CommandHandler(
            CommandSeam(
                lock=self._lock, command_lock=self._command_lock, clock=self.clock,
                config=cfg, data_root=self.data_root, publish=self._publish,
                faults=self.faults, deps=deps, sources=sources,
                runner=lambda: self.runner, install=self._install,
                loop_running=lambda: self.loop.running,
            )
        )  # fmt: skip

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

    @contextlib.contextmanager
    def exclusive(self) -> Iterator[None]:
        """Hold the live-state lock: no tick runs meanwhile (for tools and tests that
        read or reset the live state directly; keep it short, the loop waits)."""
        with self._lock:
            yield

    # ----- the tick ---------------------------------------------------------------------

    def _tick(self, info: TickInfo) -> None:
        with self._lock:
            runner = self.runner
            if runner is None:
                return
            self.ticker.tick(runner, info)
            runner.session.last_tick_compute_s = self._clock_now() - info.now_s

    def _tick_error(self, exc: BaseException, info: TickInfo) -> None:
        t = info.now_s if self.runner is None else self.runner.session.time(info.now_s)
        self.faults.record("tick", t, f"{type(exc).__name__}: {exc}")

    def _report_fault(self, event: dict[str, Any]) -> None:
        runner = self.runner
        body = {k: v for k, v in event.items() if k not in ("kind", "t_s")}
        if runner is None:
            self.pump.offer("events", make_event("fault", event["t_s"], None, body))
            return
        runner.session.emit("fault", event["t_s"], body)

    def _publish(self, topic: str, payload: Payload) -> None:
        self.pump.offer(topic, payload)

    def _offer_health(self, topic: str, payload: EngineHealth) -> None:
        self.pump.offer(topic, payload)

    # ----- commands (server.runtime._command_handler) ------------------------------------

    def handle(self, command: Command, role: Role | str) -> CommandResult:
        """Apply ``command`` if ``role`` may send it; never raises (errors are results)."""
        return self._commands.handle(command, role)

    def allowed_commands(self) -> list[AllowedCommand]:
        """What the clinician may send now, with the reason of each refusal."""
        return self._commands.allowed_commands()

    def _install(self, runner: SessionRunner) -> None:
        """Make ``runner`` the open session's (the command handler's swap)."""
        with self._lock:
            self.runner = runner
            self.ticker.reset()

    # ----- other entry points -----------------------------------------------------------

    def virtual_input(
        self, session_id: str, msg: VirtualEmgInput | Mapping[str, object] | str | bytes
    ) -> bool:
        """Feed a keyboard/mouse message to the open session's source (``update(msg)``).

        Returns False if it was dropped as stale; raises ValueError for a malformed
        message, or when ``session_id`` is not open or its source takes no input.
        """
        with self._lock:
            return feed_virtual_input(self.runner, session_id, msg)

    def store_answers(self, session_id: str, answers: Sequence[Answer]) -> int:
        """Durably store one questionnaire submission of ``session_id``; returns the
        number of items stored (all of them or, on any error, none).

        Blocks until the answers are committed. The open session's answers go through
        its own writer (the engine owns that session's only writer: a second one would
        interleave its transactions); any other session gets a short-lived writer.
        Serialised with the commands, so the session cannot be closed meanwhile.
        Raises ``DuplicateAnswerError`` (a ``ValueError``) if an item of this
        questionnaire, block and occasion was already stored; ``OSError`` from storage.
        For the open session the form must be the one waiting (else
        ``QuestionnaireClosedError``, nothing stored); storing closes it (the protocol
        continues), so the later ``questionnaire_answered`` call only confirms.
        """
        with self._command_lock:
            return store_submission(
                self.runner, self.data_root, session_id, answers, lock=self._lock,
                now=self._commands.now, unstored=self.unstored, faults=self.faults,
                timeout_s=self.config.answers_timeout_s,
            )  # fmt: skip

    def questionnaire_answered(
        self, session_id: str, questionnaire: str, occasion: int | None = None
    ) -> CommandResult:
        """The API stored a questionnaire's answers: let the runner continue."""
        return self._commands.questionnaire_answered(session_id, questionnaire, occasion)

    def snapshot(self, session_id: str | None = None) -> Snapshot:
        """Full state for a (re)connecting client."""
        with self._lock:
            runner = self.runner
            loop = loop_info(self.loop.stats())
            if runner is None or (
                session_id is not None and runner.session.session_id != session_id
            ):
                return closed_snapshot(session_id, loop, self.health.latest)
            state = self.ticker.latest_frame(runner)
            return open_snapshot(
                runner, state=state, loop=loop, health=self.health.latest,
                faults=self.faults, publish=dict(self.pump.counters()),
            )  # fmt: skip

    def sessions(self) -> list[SessionSummary]:
        """Every session under the data root, the open one marked with its phase."""
        return session_summaries(self.data_root, self.runner)

    def stats(self) -> EngineStats:
        """Loop timing, publisher counters, fault counts (for the dashboard and benchmarks)."""
        return EngineStats(
            loop=loop_info(self.loop.stats()),
            publish=self.pump.counters(),
            faults=self.faults.counts(),
            gc=self.gc.summary(),
            health=self.health.latest,
        )

    @property
    def protocols_dir(self) -> Path:
        return self.config.protocols_dir
