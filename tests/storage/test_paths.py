"""Session ids, participant codes and file names cannot leave the data root."""

from __future__ import annotations

import os
import string
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from server.storage import (
    DataRoot,
    SessionIdError,
    SessionNotFoundError,
    SessionPathError,
    safe_join,
    validate_file_name,
    validate_participant_code,
    validate_session_id,
)

BAD_IDS = [
    "../x",
    "/etc",
    "a/../../b",
    "..",
    ".",
    "",
    "a\x00b",
    "x" * 65,
    "a b",
    "-a",
    "é1",
    "a\\..\\b",
    "a\n",
    "~root",
    "a/b",
    7,
    None,
]


@pytest.mark.parametrize("bad", BAD_IDS)
def test_bad_session_ids_are_rejected(bad: object) -> None:
    with pytest.raises(SessionIdError):
        validate_session_id(bad)


@pytest.mark.parametrize("good", ["s1", "2026-03-01_P01_a", "A" * 64, "0"])
def test_good_session_ids_pass(good: str) -> None:
    assert validate_session_id(good) == good


@pytest.mark.parametrize("bad", ["P-01", "P_01", "../P", "", "p" * 33, "P01\x00"])
def test_participant_codes_are_alphanumeric(bad: str) -> None:
    with pytest.raises(SessionIdError):
        validate_participant_code(bad)


@pytest.mark.parametrize("bad", ["../x.csv", "a/b.csv", ".hidden", "a..b", "/etc/passwd", "x\x00"])
def test_bad_file_names_are_rejected(bad: str, tmp_path: Path) -> None:
    with pytest.raises(SessionIdError):
        validate_file_name(bad)
    with pytest.raises(SessionIdError):
        safe_join(tmp_path, bad)


@pytest.mark.parametrize("bad", BAD_IDS[:9])
def test_root_refuses_bad_ids_everywhere(root: DataRoot, bad: str) -> None:
    for call in (root.session_path, root.open_session):
        with pytest.raises(SessionIdError):
            call(bad)
    with pytest.raises(SessionIdError):
        root.create_session(bad, "P01")


# Candidates near the rule: the accepted alphabet mixed with separators, dots, NUL, space
# and "~" (arbitrary unicode text is almost never accepted, so it exercised the assertion
# in few of its examples), plus arbitrary text for the rest.
_ID_CHARS = string.ascii_letters + string.digits + "_-"
_NEAR_IDS = st.text(alphabet=_ID_CHARS + "./\\\x00 ~", min_size=1, max_size=70)


@pytest.fixture(scope="module")
def prop_root(tmp_path_factory: pytest.TempPathFactory) -> DataRoot:
    """One root for all the examples (session_path only reads it)."""
    return DataRoot(tmp_path_factory.mktemp("prop_root"))


# 60 examples (was 200 of st.text): most now reach the assertion instead of the rejection.
@settings(max_examples=60, deadline=None)
@given(st.one_of(_NEAR_IDS, _NEAR_IDS.map(lambda s: "a" + s), st.text(max_size=80)))
def test_any_accepted_id_stays_directly_under_the_root(prop_root: DataRoot, text: str) -> None:
    try:
        path = prop_root.session_path(text)
    except SessionIdError:
        return
    assert path.resolve().parent == prop_root.path


def test_symlinked_session_folder_escaping_the_root_is_refused(root: DataRoot, tmp_path: Path):
    outside = tmp_path / "outside"
    outside.mkdir()
    os.symlink(outside, root.path / "evil")
    with pytest.raises(SessionPathError):
        root.session_path("evil")
    with pytest.raises(SessionPathError):
        root.create_session("evil", "P01")
    assert list(outside.iterdir()) == []  # nothing was written through the link


def test_symlinked_database_escaping_the_root_is_refused(root: DataRoot, tmp_path: Path):
    store = root.create_session("real", "P01")
    (root.path / "s2").mkdir()
    os.symlink(store.db_path, root.path / "s2" / "session.sqlite")  # inside: allowed target
    assert root.open_session("s2").session_id == "real"
    (tmp_path / "elsewhere.sqlite").write_bytes(store.db_path.read_bytes())
    (root.path / "s3").mkdir()
    os.symlink(tmp_path / "elsewhere.sqlite", root.path / "s3" / "session.sqlite")
    with pytest.raises(SessionPathError):
        root.open_session("s3")


def test_missing_session_is_a_clear_error(root: DataRoot) -> None:
    with pytest.raises(SessionNotFoundError, match=r"session 'nope' not found under"):
        root.open_session("nope")


def test_safe_join_keeps_good_names_under_base(tmp_path: Path) -> None:
    assert safe_join(tmp_path, "sub-P01", "a.tsv") == tmp_path.resolve() / "sub-P01" / "a.tsv"
