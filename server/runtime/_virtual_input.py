"""Keyboard/mouse input for the open session's source (the virtual EMG input).

The API forwards the participant page's key and mouse messages; a source that takes
them has an ``update(msg)`` method (``server.acquisition.keyboard``). The message goes
to the source under the front end's source lock, so it never interleaves with a read.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from server.acquisition.keyboard import VirtualEmgInput

if TYPE_CHECKING:
    from server.runtime._runner import SessionRunner


def feed_virtual_input(
    runner: SessionRunner | None,
    session_id: str,
    msg: VirtualEmgInput | Mapping[str, object] | str | bytes,
) -> bool:
    """Hand ``msg`` to the source of ``runner``'s session (call with the engine lock).

    Returns False if the source dropped it as stale; raises ValueError for a malformed
    message, or when ``session_id`` is not open or its source takes no input.
    """
    if runner is None or runner.session.session_id != session_id:
        raise ValueError(f"session {session_id!r} is not open")
    fe = runner.session.frontend
    update = getattr(fe.source, "update", None) if fe is not None else None
    if update is None:
        raise ValueError("the session's source takes no keyboard/mouse input")
    with fe.source_lock:
        return bool(update(msg))
