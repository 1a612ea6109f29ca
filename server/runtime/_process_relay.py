"""Relaying what the engine process publishes: its queue's items, in batches, to a
delivery function in the web server's process.

Of a batch's ``state`` frames only the newest goes out: a web server that fell behind
(a loaded machine) catches up at once instead of relaying ever older frames
(measured: seconds of backlog). Events, faults and the rest all go out, in order.
"""

from __future__ import annotations

import contextlib
import queue as queue_mod
from collections.abc import Callable
from typing import Any

RELAY_BATCH = 256

__all__ = ["RELAY_BATCH", "relay"]


def relay(
    q: Any,
    current: Callable[[], bool],
    deliver: Callable[[str, Any], None],
    skipped: Callable[[], None],
) -> None:
    """Hand ``q``'s ``(topic, payload)`` items to ``deliver`` until the item
    ``(None, ...)``, a closed queue, or ``current()`` turning False (checked every
    0.5 s at the latest); ``skipped()`` is called for each older state frame left out."""
    while current():
        try:
            items = [q.get(timeout=0.5)]
        except queue_mod.Empty:
            continue
        except (EOFError, OSError, ValueError):
            return
        # Whatever else is queued already goes out now (see the module docstring).
        with contextlib.suppress(queue_mod.Empty, EOFError, OSError, ValueError):
            while len(items) < RELAY_BATCH:
                items.append(q.get_nowait())
        newest = max((i for i, item in enumerate(items) if item[0] == "state"), default=-1)
        for i, (topic, payload) in enumerate(items):
            if topic is None:
                return
            if topic == "state" and i != newest:
                skipped()
                continue
            deliver(topic, payload)
