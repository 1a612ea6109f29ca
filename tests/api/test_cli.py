"""``impedance-lab users`` and the first-run parts of ``impedance-lab serve``."""

from __future__ import annotations

import io
import sys

import pytest

from server.api import create_app
from server.cli import build_parser, main
from server.cli.serve import first_run, settings_from_args, startup_links

from ._support import make_session, make_settings


def _run(monkeypatch: pytest.MonkeyPatch, argv: list[str], stdin: str = "") -> int:
    monkeypatch.setattr(sys, "stdin", io.StringIO(stdin))
    # Cheap argon2 costs for test speed only (read by the CLI like by the server).
    monkeypatch.setenv("IMPEDANCE_LAB_ARGON2_TIME_COST", "1")
    monkeypatch.setenv("IMPEDANCE_LAB_ARGON2_MEMORY_KIB", "8192")
    monkeypatch.setenv("IMPEDANCE_LAB_ARGON2_PARALLELISM", "1")
    return main(argv)


def test_users_add_list_passwd_remove(tmp_path, monkeypatch, capsys) -> None:
    d = str(tmp_path / "data")
    assert (
        _run(
            monkeypatch,
            ["users", "--data-dir", d, "add", "alice", "--password-stdin"],
            "first long password\n",
        )
        == 0
    )
    assert _run(monkeypatch, ["users", "--data-dir", d, "list"]) == 0
    assert "alice" in capsys.readouterr().out
    # A duplicate name, a short password and an unknown account: exit 2 with the field.
    assert (
        _run(
            monkeypatch,
            ["users", "--data-dir", d, "add", "alice", "--password-stdin"],
            "another long password\n",
        )
        == 2
    )
    assert (
        _run(monkeypatch, ["users", "--data-dir", d, "add", "bob", "--password-stdin"], "short\n")
        == 2
    )
    assert "password" in capsys.readouterr().err
    assert (
        _run(
            monkeypatch,
            ["users", "--data-dir", d, "passwd", "alice", "--password-stdin"],
            "second long password\n",
        )
        == 0
    )
    from server.api import AccountStore, AuthDb

    store = AccountStore(AuthDb(tmp_path / "data" / "auth.sqlite"))
    assert "$argon2id$v=19$m=8192,t=1,p=1$" in _hash_of(tmp_path, "alice")
    assert store.verify("alice", "second long password")
    assert (
        _run(
            monkeypatch,
            ["users", "--data-dir", d, "passwd", "nobody", "--password-stdin"],
            "x" * 12 + "\n",
        )
        == 2
    )
    assert _run(monkeypatch, ["users", "--data-dir", d, "remove", "alice"]) == 0
    assert store.count() == 0


def _hash_of(tmp_path, name: str) -> str:
    import sqlite3

    with sqlite3.connect(tmp_path / "data" / "auth.sqlite") as c:
        return c.execute("SELECT password_hash FROM users WHERE name = ?", (name,)).fetchone()[0]


def test_serve_options_and_defaults(monkeypatch) -> None:
    parser = build_parser()
    args = parser.parse_args(["serve"])
    s = settings_from_args(args)
    assert (s.host, s.port, str(s.data_dir), s.allow_lab_network) == (
        "127.0.0.1",
        8000,
        "sessions",
        False,
    )
    args = parser.parse_args(
        [
            "serve",
            "--host",
            "0.0.0.0",
            "--port",
            "9000",
            "--data-dir",
            "/tmp/x",
            "--allow-lab-network",
            "--no-3d",
        ]
    )
    s = settings_from_args(args)
    assert (s.host, s.port, s.allow_lab_network, s.viser_enabled) == ("0.0.0.0", 9000, True, False)


def test_serve_refuses_a_network_bind_without_opt_in(monkeypatch, capsys) -> None:
    assert main(["serve", "--host", "0.0.0.0", "--no-3d"]) == 2
    assert "allow-lab-network" in capsys.readouterr().err


def test_first_run_creates_admin_once_and_links(tmp_path) -> None:
    app = create_app(make_settings(tmp_path))
    svc = app.state.services
    password = first_run(svc)
    assert password and svc.accounts.verify("admin", password)
    assert first_run(svc) is None  # never twice, never a second password
    observer, participant = startup_links(svc, "http://127.0.0.1:8000", observer_link=True)
    assert observer is not None and participant is None
    assert observer.startswith("http://127.0.0.1:8000/observe/")
    make_session(svc.data_root, "S1")
    observer2, participant = startup_links(svc, "http://127.0.0.1:8000", observer_link=True)
    assert observer2 == observer  # an active link is reused, not multiplied
    # No participant link is minted at startup (tests/security/test_startup.py).
    assert participant is None
    link = svc.links.create("participant", "S1")
    participant = startup_links(svc, "http://127.0.0.1:8000")[1]
    assert participant is not None and f"/p/{link.token}" in participant and "S1" in participant
