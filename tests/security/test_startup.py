"""A restart of ``serve`` mints no credentials (issue 13, item 7).

``serve`` used to create a participant link for the newest session whenever none was
active, so revoking every link and restarting brought back a valid one (and printed
it); the same code created an unscoped observer link on every start. Now startup
never creates a participant link, prints how to make one, and creates the unscoped
observer link only when asked (``--observer-link`` / ``startup_observer_link``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from server.api import create_app
from server.cli.serve import register, settings_from_args, startup_lines, startup_links
from tests.api._support import make_session, make_settings


def _restart(tmp_path: Path, **overrides: object):  # type: ignore[no-untyped-def]
    """A fresh app on the same data root: what a restart of ``serve`` opens."""
    return create_app(make_settings(tmp_path, **overrides)).state.services


def test_restart_does_not_bring_back_revoked_participant_links(tmp_path: Path) -> None:
    svc = _restart(tmp_path)
    make_session(svc.data_root, "S1")
    for _ in range(2):
        svc.links.revoke(svc.links.create("participant", "S1").id)
    before = svc.links.list()
    svc = _restart(tmp_path)
    observer, participant = startup_links(svc, "http://127.0.0.1:8000")
    assert participant is None and observer is None
    assert [x.id for x in svc.links.list()] == [x.id for x in before]  # nothing minted
    assert not any(x.active for x in svc.links.list())
    text = "\n".join(startup_lines(observer, participant))
    assert "/p/" not in text and "/observe/" not in text
    assert "dashboard" in text and "--observer-link" in text


def test_an_active_participant_link_is_shown_not_multiplied(tmp_path: Path) -> None:
    svc = _restart(tmp_path)
    make_session(svc.data_root, "S1")
    link = svc.links.create("participant", "S1")
    _, participant = startup_links(svc, "http://127.0.0.1:8000")
    assert participant is not None and link.token in participant
    assert len(svc.links.list()) == 1


def test_the_unscoped_observer_link_is_opt_in(tmp_path: Path) -> None:
    svc = _restart(tmp_path)
    assert startup_links(svc, "http://h:1")[0] is None
    assert svc.links.list(role="observer") == []
    first, _ = startup_links(svc, "http://h:1", observer_link=True)
    again, _ = startup_links(svc, "http://h:1", observer_link=True)
    assert first is not None and first == again  # reused while active
    assert len(svc.links.list(role="observer")) == 1


def test_observer_link_flag_and_setting(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    assert settings_from_args(parser.parse_args(["serve"])).startup_observer_link is False
    args = parser.parse_args(["serve", "--observer-link"])
    assert settings_from_args(args).startup_observer_link is True
    monkeypatch.setenv("IMPEDANCE_LAB_STARTUP_OBSERVER_LINK", "1")
    assert settings_from_args(parser.parse_args(["serve"])).startup_observer_link is True
