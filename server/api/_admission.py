"""Who may open one more websocket: connection caps per role and per link (pure).

A single observer link once opened 64 sockets and thereby locked the participant and
the clinician out (one cap for everyone). Capacity is now reserved by role:

- the **clinician** (logged in) is always admitted;
- the **participant of the open session** is always admitted, up to ``per_link``
  connections of its link (a page that reconnects in a loop hurts only itself);
- **observers** (their websockets and their 3D relays alike) share ``observers``
  connections, and each link has at most ``per_link``;
- everyone who is not reserved (observers, participants of sessions that are not
  open) shares ``unreserved`` connections (``ws_max_clients``).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol


class Connection(Protocol):
    """What admission needs to know of a live connection (a hub channel or a relay)."""

    @property
    def role(self) -> str: ...

    @property
    def key(self) -> str: ...

    @property
    def reserved(self) -> bool: ...


@dataclass(frozen=True, slots=True)
class ConnectionCaps:
    """Caps on connections; see the module docstring."""

    unreserved: int
    observers: int
    per_link: int


def admits(
    caps: ConnectionCaps,
    live: Iterable[Connection],
    role: str,
    key: str,
    *,
    reserved: bool,
) -> bool:
    """True if one more connection of ``role`` with credential ``key`` may open."""
    if role == "clinician":
        return True
    same_key = unreserved = observers = 0
    for c in live:
        if c.role == "clinician":
            continue
        same_key += c.key == key
        unreserved += not c.reserved
        observers += c.role == "observer"
    if same_key >= caps.per_link:
        return False
    if reserved:
        return True
    if role == "observer" and observers >= caps.observers:
        return False
    return unreserved < caps.unreserved
