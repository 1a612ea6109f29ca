"""The engine's ``records_wake`` setting reaches the session's writer, created or reopened.

The live default commits every durable record at once (DESIGN §4); a headless engine
(the in-silico study) lets records ride the writer's interval commits. Either way the
session stores the same events.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from server.demo import HeadlessEngine
from server.runtime import EngineConfig
from tests.runtime.conftest import PROTOCOLS, Rig


@pytest.mark.parametrize("wake", [True, False])
def test_the_setting_reaches_the_writer_and_the_events_are_stored(
    tmp_path: Path, wake: bool
) -> None:
    rig = Rig(tmp_path, records_wake=wake)
    try:
        rig.cmd(type="create_session", participant_code="P31", protocol="demo.toml")
        session = rig.runner.session
        assert session.writer.records_wake is wake
        sid = session.session_id
        rig.run(0.2)  # and the writer flushed
        kinds = [e.kind for e in rig.engine.data_root.open_session(sid).events()]
        assert "session_created" in kinds, kinds
    finally:
        rig.engine.stop()
    again = Rig(tmp_path, records_wake=wake)
    try:
        again.cmd(type="open_session", session_id=sid)
        assert again.runner.session.writer.records_wake is wake  # the reopened one too
    finally:
        again.engine.stop()


def test_the_live_default_wakes_and_the_headless_engine_does_not(tmp_path: Path) -> None:
    assert EngineConfig().records_wake is True
    headless = HeadlessEngine(
        tmp_path / "data", PROTOCOLS, trainer=None, dataset=None, tick_hz=62.5,
        on_event=lambda e: None,
    )  # fmt: skip
    try:
        assert headless.engine.config.records_wake is False
    finally:
        headless.engine.stop()
