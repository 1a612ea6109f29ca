"""Token comparisons never fail on odd input (found by the schema fuzzing, issue 13).

``hmac.compare_digest`` raises TypeError for a str with non-ASCII characters, so a
CSRF field or header such as ``\\x80`` made a 500 instead of a 403."""

from __future__ import annotations

from typing import Any

from server.api._security import check_signature, tokens_equal
from tests.api.conftest import Env


def test_non_ascii_tokens_compare_unequal() -> None:
    assert tokens_equal("\x80", "abc") is False
    assert tokens_equal("é" * 43, "a" * 43) is False
    assert check_signature(b"k", "link", "t", "\x80" * 64) is False
    assert tokens_equal("abc", "abc") is True


def test_a_non_ascii_csrf_token_is_a_403_not_a_500(make_env: Any) -> None:
    env: Env = make_env()
    env.login()
    r = env.client.post("/api/links", json={"role": "observer"}, headers={"X-CSRF-Token": b"\x80"})
    assert r.status_code == 403, r.text
    r = env.client.post("/logout", data={"csrf_token": "\x80"}, follow_redirects=False)
    assert r.status_code == 403, r.text
