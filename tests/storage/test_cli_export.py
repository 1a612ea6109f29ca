"""``impedance-lab export``: files written, clear errors for bad or missing sessions."""

from __future__ import annotations

import json

import pytest

from server.cli import main


def test_export_command_writes_the_files(filled, root, tmp_path, capsys) -> None:
    out = tmp_path / "out"
    rc = main(["export", "s01", "--format", "csv", "--out", str(out), "--data-dir", str(root.path)])
    assert rc == 0
    assert "exported session 's01' as csv" in capsys.readouterr().out
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["tables"]["state"]["rows"] == filled.stream_rows("state")


@pytest.mark.parametrize(
    ("session", "message"),
    [("nope", "session 'nope' not found"), ("../s01", "session id '../s01' is not allowed")],
)
def test_export_command_reports_bad_sessions(root, tmp_path, capsys, session, message) -> None:
    rc = main(["export", session, "--out", str(tmp_path / "o"), "--data-dir", str(root.path)])
    assert rc == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_export_command_needs_an_existing_data_dir(tmp_path, capsys) -> None:
    rc = main(["export", "s1", "--out", str(tmp_path / "o"), "--data-dir", str(tmp_path / "no")])
    assert rc == 2 and "is not a folder" in capsys.readouterr().err
    assert not (tmp_path / "no").exists()


@pytest.mark.parametrize("form", ["folder", "database"])
def test_export_takes_a_session_folder_like_analyze(filled, root, tmp_path, capsys, form) -> None:
    folder = root.path / "s01"
    arg = folder if form == "folder" else folder / "session.sqlite"
    out = tmp_path / "out"
    rc = main(["export", str(arg), "--format", "csv", "--out", str(out)])  # no --data-dir
    assert rc == 0, capsys.readouterr().err
    assert "exported session 's01' as csv" in capsys.readouterr().out
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["tables"]["state"]["rows"] == filled.stream_rows("state")
