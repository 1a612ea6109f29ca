"""The admission rule itself (``server/api/_admission.py``), case by case (pure)."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from server.api._admission import ConnectionCaps, admits

CAPS = ConnectionCaps(unreserved=4, observers=3, per_link=2)


@dataclass(frozen=True)
class C:
    role: str
    key: str
    reserved: bool = False


def _observers(*keys: str) -> list[C]:
    return [C("observer", k) for k in keys]


@pytest.mark.parametrize(
    ("live", "role", "key", "reserved", "expected"),
    [
        (_observers("a", "b", "c"), "clinician", "s", True, True),  # always
        ([C("clinician", "s")] * 50, "observer", "a", False, True),  # clinicians use none
        (_observers("a", "a"), "observer", "a", False, False),  # the link's cap
        (_observers("a", "b", "c"), "observer", "d", False, False),  # observers' cap
        (_observers("a", "b", "c"), "participant", "p", True, True),  # open session's
        (_observers("a", "b", "c"), "participant", "q", False, True),  # 3 of 4 unreserved
        ([*_observers("a", "b", "c"), C("participant", "q")], "participant", "r", False, False),
        ([C("participant", "p", True)] * 2, "participant", "p", True, False),  # its link's cap
        ([C("participant", "p", True)] * 9, "observer", "a", False, True),  # reserved: not counted
    ],
)
def test_admits(live: list[C], role: str, key: str, reserved: bool, expected: bool) -> None:
    assert admits(CAPS, live, role, key, reserved=reserved) is expected
