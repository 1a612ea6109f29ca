"""The writer's SQLite settings: the live engine keeps DESIGN §4's, only a headless one
writes in-silico (no fsync), and a setting of the headless engine cannot reach the
live server (its config, its app settings, a created or reopened session)."""

from __future__ import annotations

from pathlib import Path

import pytest

from server.api._settings import Settings
from server.demo import HeadlessEngine
from server.runtime import EngineConfig
from server.storage import INSILICO_WRITES, LIVE_WRITES
from tests.runtime.conftest import PROTOCOLS, Rig


def _writer_of(rig: Rig, sid: str | None = None) -> object:
    if sid is None:
        rig.cmd(type="create_session", participant_code="P41", protocol="demo.toml")
    else:
        rig.cmd(type="open_session", session_id=sid)
    writer = rig.runner.session.writer
    writer.flush()  # its thread has opened the connection
    return writer


def test_the_live_engine_writes_with_the_live_settings_created_and_reopened(
    tmp_path: Path,
) -> None:
    rig = Rig(tmp_path)
    try:
        w = _writer_of(rig)
        assert w.settings is LIVE_WRITES  # type: ignore[attr-defined]
        # what SQLite itself reports: WAL, NORMAL (1) between records' FULL commits
        assert w.applied["journal_mode"] == "wal"  # type: ignore[attr-defined]
        assert w.applied["synchronous"] == "1"  # type: ignore[attr-defined]
        assert w.commit_interval_s == 0.05  # type: ignore[attr-defined]
        sid = rig.runner.session.session_id
    finally:
        rig.engine.stop()
    again = Rig(tmp_path)
    try:
        assert _writer_of(again, sid).settings is LIVE_WRITES  # type: ignore[attr-defined]
    finally:
        again.engine.stop()


def test_the_headless_engine_writes_in_silico(tmp_path: Path) -> None:
    he = HeadlessEngine(
        tmp_path / "data", PROTOCOLS, trainer=None, dataset=None, tick_hz=62.5,
        on_event=lambda e: None,
    )  # fmt: skip
    try:
        assert he.engine.config.write_mode == "insilico"
        he.cmd(type="create_session", participant_code="P42", protocol="demo.toml")
        writer = he.engine.runner.session.writer  # type: ignore[union-attr]
        writer.flush()
        assert writer.settings is INSILICO_WRITES
        assert writer.applied["synchronous"] == "0"  # OFF
        assert writer.applied["journal_mode"] == "truncate"
        assert writer.commit_interval_s == 0.2
    finally:
        he.engine.stop()


def test_no_headless_setting_reaches_the_live_servers_config(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    assert EngineConfig().write_mode == "live"
    # the server builds its engine's config from its app settings: an environment
    # variable named like the headless setting is not one of them
    monkeypatch.setenv("IMPEDANCE_LAB_WRITE_MODE", "insilico")
    assert EngineConfig.from_settings(Settings()).write_mode == "live"
    with pytest.raises(ValueError, match="write mode 'fast'"):
        EngineConfig(write_mode="fast")
