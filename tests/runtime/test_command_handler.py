"""The command handler through its seam alone, with no Engine: what it needs of the
engine is the ``CommandSeam`` (server/runtime/_command_handler.py), nothing more.

The engine's own command behaviour is tested through ``Engine.handle`` everywhere else
in tests/runtime; these tests pin the seam: the open runner is read and installed only
through ``runner()`` and ``install()``, the swap runs under the command lock, and the
handler never raises."""

from __future__ import annotations

import dataclasses
import threading
from pathlib import Path
from typing import Any

from server.runtime import FakeClock, Role, parse_command
from server.runtime._allowed import SessionFacts, allowed_commands
from server.runtime._command_handler import CommandHandler, CommandSeam
from server.runtime._config import EngineConfig
from server.runtime._faults import FaultLog
from server.runtime._lifecycle import close_session
from server.runtime._runner import RunnerDeps, SessionRunner
from server.runtime._select import SourceContext
from server.runtime._sources import make_source
from server.storage import DataRoot
from tests.runtime._doubles import SimpleController
from tests.runtime.conftest import PROTOCOLS


class _Side:
    """The engine's side of the seam: one runner slot, and a log of the swaps."""

    def __init__(self, tmp_path: Path, runner: Any = None) -> None:
        self.clock = FakeClock(t0_s=100.0)
        self.lock = threading.RLock()
        self.command_lock = threading.Lock()
        self.slot: SessionRunner | None = runner
        self.installed: list[tuple[SessionRunner, bool]] = []
        self.published: list[str] = []
        cfg = EngineConfig(protocols_dir=PROTOCOLS, synchronous_publish=True)
        root = DataRoot(tmp_path / "data")
        self.seam = CommandSeam(
            lock=self.lock,
            command_lock=self.command_lock,
            clock=self.clock,
            config=cfg,
            data_root=root,
            publish=lambda topic, payload: self.published.append(topic),
            faults=FaultLog(lambda event: None),
            deps=RunnerDeps(
                controller_factory=lambda model: SimpleController(),
                trainer=None,
                dataset_builder=lambda s: {"session_id": s.session_id},
                inline_training=True,
            ),
            sources=SourceContext(make_source, self.clock, cfg, root.path, self.lock),
            runner=lambda: self.slot,
            install=self._install,
            loop_running=lambda: False,
        )

    def _install(self, runner: SessionRunner) -> None:
        self.installed.append((runner, self.command_lock.locked()))
        with self.lock:
            self.slot = runner


def _send(handler: CommandHandler, role: Role = Role.CLINICIAN, **data: Any) -> Any:
    return handler.handle(parse_command(data), role)


def test_without_a_session_every_refusal_is_a_result(tmp_path: Path) -> None:
    side = _Side(tmp_path)
    handler = CommandHandler(side.seam)
    res = _send(handler, Role.OBSERVER, type="pause")
    assert (res.ok, res.message) == (False, "role observer may not send pause")
    res = _send(handler, type="pause")
    assert (res.ok, res.message) == (False, "no session is open")
    res = handler.questionnaire_answered("S1", "paper")
    assert (res.ok, res.message) == (False, "session 'S1' is not open")
    assert handler.allowed_commands() == allowed_commands(SessionFacts(open=False))
    assert handler.now() == 100.0  # no session: the loop clock
    assert side.installed == []


def test_an_unexpected_error_of_the_engine_side_becomes_a_result(tmp_path: Path) -> None:
    side = _Side(tmp_path)

    def broken() -> SessionRunner | None:
        raise RuntimeError("slot gone")

    handler = CommandHandler(dataclasses.replace(side.seam, runner=broken))
    res = _send(handler, type="pause")
    assert (res.ok, res.message) == (False, "internal error: RuntimeError: slot gone")
    assert not side.command_lock.locked()  # released on the way out


def test_a_created_session_is_installed_through_the_seam_under_the_command_lock(
    tmp_path: Path,
) -> None:
    side = _Side(tmp_path)
    handler = CommandHandler(side.seam)
    res = _send(handler, type="create_session", participant_code="P01", protocol="demo.toml")
    assert res.ok, res.message
    ((runner, under_command_lock),) = side.installed
    try:
        assert under_command_lock and not side.command_lock.locked()
        sid = runner.session.session_id
        assert side.slot is runner
        assert res.message == f"session {sid} open"
        assert res.data == {"session_id": sid, "phase": runner.phase}
        # The open session's time, not the loop clock, once a session is open.
        assert handler.now() == runner.session.t_sim_s
        # A stale tab naming another session is refused by name; the same id is a no-op.
        res = _send(handler, type="pause", session_id="other")
        assert res.message == f"session other is not the open session ({sid})"
        res = _send(handler, type="open_session", session_id=sid)
        assert (res.ok, res.message) == (True, "already open")
        assert len(side.installed) == 1
        res = handler.questionnaire_answered("not-open", "paper")
        assert (res.ok, res.message) == (False, "session 'not-open' is not open")
    finally:
        close_session(runner)
