"""What the virtual participant sees: the screen callable's answer, and its reading.

The runtime (or a test) gives the participant a callable that tells what the screen
shows now: a :class:`ScreenView`, a pair ``(cursor_rad, target_rad)`` (either may be
None), or None (nothing shown). ``as_view`` reads any of them the same way.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True, slots=True)
class ScreenView:
    """What the participant's screen shows: cursor and target [rad] (None: not shown), the
    acquisition cue (fe, urd) [rad] and its co-contraction instruction, if any."""

    cursor_rad: float | None = None
    target_rad: float | None = None
    cue_rad: tuple[float, float] | None = None
    instruction: str | None = None


ScreenFn = Callable[[], "ScreenView | tuple[float | None, float | None] | None"]
View = tuple[float | None, float | None, tuple[float, float] | None, str | None]
BLANK: View = (None, None, None, None)


def as_view(v: Any) -> View:
    """(cursor, target, cue, instruction) of what ``screen()`` returned."""
    if v is None:
        return BLANK
    if isinstance(v, ScreenView):
        return v.cursor_rad, v.target_rad, v.cue_rad, v.instruction
    cursor, target = v
    return cursor, target, None, None
