"""The browser code's message types (web/static/js/messages.js) name the live payloads'
fields exactly (server/runtime/payloads.py).

messages.js is what TypeScript checks the pages against (`make check-js`); a field added
to, renamed in or removed from a payload without it would let the pages read a field
that is not sent, or miss a new one, while both checks pass. Each ``@typedef {object}``
there is compared with the payload struct of the same name, by wire name.
"""

from __future__ import annotations

import re
from pathlib import Path

import msgspec
import pytest

from server.runtime import payloads

MESSAGES_JS = Path(__file__).resolve().parents[2] / "web" / "static" / "js" / "messages.js"
_TYPEDEF = re.compile(r"@typedef \{object\} (\w+)")
_PROPERTY = re.compile(r"@property \{[^}]*\} \[?(\w+)")


def _typedefs() -> dict[str, set[str]]:
    """Each ``@typedef {object}`` block's name and property names."""
    out = {}
    for block in re.findall(r"/\*\*(.*?)\*/", MESSAGES_JS.read_text(encoding="utf-8"), re.S):
        m = _TYPEDEF.search(block)
        if m is not None:
            out[m.group(1)] = set(_PROPERTY.findall(block))
    return out


def test_the_typedefs_are_found() -> None:
    # The parse itself: the five object typedefs the pages read the payloads through.
    assert set(_typedefs()) == {
        "StateFrame", "ScreenInfo", "QuestionnaireDue", "ActivityInfo", "SessionInfo",
    }  # fmt: skip


@pytest.mark.parametrize("name", sorted(_typedefs()))
def test_a_typedef_has_its_payloads_fields(name: str) -> None:
    struct = getattr(payloads, name, None)
    assert struct is not None, f"messages.js: {name} is no payload of server/runtime/payloads.py"
    wire = {f.encode_name for f in msgspec.structs.fields(struct)}
    js = _typedefs()[name]
    assert not js - wire, f"messages.js {name}: not sent by the server: {sorted(js - wire)}"
    assert not wire - js, f"messages.js {name}: sent but not typed: {sorted(wire - js)}"
