"""The engine's command handling: role check, refusals, session swaps, dispatch.

``CommandHandler.handle`` is what ``Engine.handle`` does: it checks the role, that the
command names the open session and the allowed-commands rule (``_allowed``), then
creates or opens a session itself or hands the command to ``apply_command``
(``_dispatch``). It never raises: every error becomes a refused ``CommandResult``.

The handler holds no live state of its own. What it needs from the engine is the
``CommandSeam``: the two locks, the clock, what creating a session takes, and two
callables, ``runner()`` (the open session's runner, read where the engine's tick reads
it) and ``install(runner)`` (the swap into the live state, under the live-state lock).
Commands run on the caller's thread, serialised by ``command_lock``; slow work runs
without the live-state ``lock`` (module docstring of ``server.runtime.engine``).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass

from pydantic import JsonValue

from server.runtime._activity import CommandRefusedError
from server.runtime._allowed import AllowedCommand, SessionFacts, allowed_commands, refusal
from server.runtime._clock import Clock
from server.runtime._config import EngineConfig
from server.runtime._dispatch import apply_command
from server.runtime._faults import FaultLog
from server.runtime._gc import freeze as gc_freeze
from server.runtime._lifecycle import close_session, create_session, open_session
from server.runtime._runner import RunnerDeps, SessionRunner
from server.runtime._select import SourceContext
from server.runtime._session import Publish
from server.runtime.commands import (
    Command,
    CommandResult,
    CreateSession,
    OpenSession,
    Role,
    is_allowed,
)
from server.storage import DataRoot

__all__ = ["CommandHandler", "CommandSeam"]

_log = logging.getLogger("server.runtime.engine")  # the engine's log, as before the move


@dataclass(frozen=True, slots=True)
class CommandSeam:
    """What command handling needs from the engine.

    ``lock``: the live-state lock the loop ticks under; ``command_lock``: serialises
    commands (and ``Engine.store_answers``); ``clock``: loop time (s); ``config``,
    ``data_root``, ``publish``, ``faults``, ``deps``: what creating or reopening a
    session takes; ``sources``: what selecting a source takes; ``runner()``: the open
    session's runner or None; ``install(runner)``: make ``runner`` the open one (takes
    ``lock``); ``loop_running()``: whether the loop thread runs.
    """

    lock: threading.RLock
    command_lock: threading.Lock
    clock: Clock
    config: EngineConfig
    data_root: DataRoot
    publish: Publish
    faults: FaultLog
    deps: RunnerDeps
    sources: SourceContext
    runner: Callable[[], SessionRunner | None]
    install: Callable[[SessionRunner], None]
    loop_running: Callable[[], bool]


class CommandHandler:
    """Applies commands to the engine's open session through a ``CommandSeam``."""

    def __init__(self, seam: CommandSeam) -> None:
        self._seam = seam

    def handle(self, command: Command, role: Role | str) -> CommandResult:
        """Apply ``command`` if ``role`` may send it; never raises (errors are results)."""
        if not is_allowed(role, command.type):
            return CommandResult(ok=False, message=f"role {role!s} may not send {command.type}")
        try:
            with self._seam.command_lock:
                return self._dispatch(command)
        except CommandRefusedError as exc:
            return CommandResult(ok=False, message=str(exc))
        except (ValueError, OSError) as exc:
            return CommandResult(ok=False, message=str(exc))
        except Exception as exc:  # never into the API; logged for the developer
            _log.exception("command %s failed", command.type)
            return CommandResult(ok=False, message=f"internal error: {type(exc).__name__}: {exc}")

    def now(self) -> float:
        """Session time for a command: the last simulated step (commands run between
        ticks; the state machines must never see time go backwards)."""
        runner = self._seam.runner()
        return self._seam.clock.now() if runner is None else runner.session.t_sim_s

    def allowed_commands(self) -> list[AllowedCommand]:
        """What the clinician may send now, with the reason of each refusal."""
        with self._seam.lock:
            runner = self._seam.runner()
            if runner is None:
                return allowed_commands(SessionFacts(open=False))
            return runner.allowed_commands()

    def questionnaire_answered(
        self, session_id: str, questionnaire: str, occasion: int | None = None
    ) -> CommandResult:
        """The API stored a questionnaire's answers: let the runner continue."""
        try:
            with self._seam.lock:
                runner = self._seam.runner()
                if runner is None or runner.session.session_id != session_id:
                    raise CommandRefusedError(f"session {session_id!r} is not open")
                runner.questionnaire_answered(self.now(), questionnaire, occasion)
            return CommandResult(ok=True, message="questionnaire recorded", data=self._brief())
        except CommandRefusedError as exc:
            return CommandResult(ok=False, message=str(exc))

    # ----- one command, under the command lock --------------------------------------------

    def _current(self, command: Command) -> SessionRunner:
        runner = self._seam.runner()
        if runner is None:
            raise CommandRefusedError("no session is open")
        if command.session_id is not None and command.session_id != runner.session.session_id:
            open_id = runner.session.session_id
            raise CommandRefusedError(
                f"session {command.session_id} is not the open session ({open_id})"
            )
        return runner

    def _refusal(self, cmd: Command) -> str | None:
        with self._seam.lock:
            runner = self._seam.runner()
            facts = SessionFacts(open=False) if runner is None else runner.facts()
        return refusal(facts, cmd)

    def _dispatch(self, cmd: Command) -> CommandResult:
        if not isinstance(cmd, CreateSession | OpenSession):
            self._current(cmd)  # a stale tab naming another session learns that first
        reason = self._refusal(cmd)  # the rule the snapshot shows, before anything starts
        if reason is not None:
            return CommandResult(ok=False, message=reason, data=self._brief())
        if isinstance(cmd, CreateSession | OpenSession):
            return self._swap_session(cmd)
        runner = self._current(cmd)
        seam = self._seam
        message = apply_command(runner, cmd, lock=seam.lock, now=self.now, sources=seam.sources)
        return self._ok(message)

    def _ok(self, message: str) -> CommandResult:
        return CommandResult(ok=True, message=message, data=self._brief())

    def _brief(self) -> dict[str, JsonValue]:
        runner = self._seam.runner()
        if runner is None:
            return {"phase": "idle"}
        return {"session_id": runner.session.session_id, "phase": runner.phase}

    def _swap_session(self, cmd: CreateSession | OpenSession) -> CommandResult:
        seam = self._seam
        old = seam.runner()
        if old is not None and old.activity is not None:
            raise CommandRefusedError(
                f"{old.activity.phase} is running in the open session; abort it"
            )
        cfg = seam.config
        t0_s = seam.clock.now()
        if isinstance(cmd, CreateSession):
            runner = create_session(
                seam.data_root, cfg.protocols_dir, cmd.participant_code, cmd.protocol,
                runtime_meta=cfg.describe(), clock_t0_s=t0_s, publish=seam.publish,
                faults=seam.faults, deps=seam.deps,
            )  # fmt: skip
        else:
            if old is not None and old.session.session_id == cmd.session_id:
                return CommandResult(ok=True, message="already open", data=self._brief())
            runner = open_session(
                seam.data_root, cmd.session_id, clock_t0_s=t0_s, publish=seam.publish,
                faults=seam.faults, deps=seam.deps,
            )  # fmt: skip
        seam.install(runner)
        if old is not None:
            close_session(old)
        if seam.loop_running() and cfg.gc_freeze:
            gc_freeze()  # the new session's objects (protocol, store, plan) are long-lived
        runner.session_changed(runner.session.time(seam.clock.now()))
        return self._ok(f"session {runner.session.session_id} open")
