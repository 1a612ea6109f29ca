"""What is said when the engine process dies: the death record, the fault event the
session's staff see, and the ``health`` payload while no engine runs.

The dashboard keeps working on these while the process is down: it shows the cause
and offers the restart (``can_restart``).
"""

from __future__ import annotations

import signal
from collections.abc import Sequence
from datetime import UTC, datetime
from typing import Any

from server.runtime._payload_health import EngineHealth
from server.runtime.payloads import Event, make_event

__all__ = ["death_fault", "death_record", "down_health", "how_it_ended"]


def how_it_ended(exitcode: int | None) -> str:
    """``exitcode`` (a ``Process.exitcode``) in words: "killed by SIGKILL", "exited with code 1"."""
    if exitcode is not None and exitcode < 0:
        try:
            return f"killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exited with code {exitcode}"


def death_record(pid: int | None, exitcode: int | None, session_id: str | None) -> dict[str, Any]:
    """How the process ``pid`` ended (``exitcode`` negative: killed by that signal),
    when (UTC), and the session that was open (to reopen on restart)."""
    return {
        "pid": pid,
        "exitcode": exitcode,
        "at_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "message": f"the engine process (pid {pid}) {how_it_ended(exitcode)}",
        "session_id": session_id,
    }


def death_fault(death: dict[str, Any], deaths: int) -> Event:
    """The ``fault`` event for ``death`` (a ``death_record``), the ``deaths``-th one."""
    return make_event(
        "fault",
        None,
        death["session_id"],
        {
            "fault": "engine",
            "message": f"{death['message']}: the live loop stopped; stored data are"
            " kept; restart the engine to reopen the session",
            "count": deaths,
            "since_last": 1,
        },
    )


def down_health(
    death: dict[str, Any] | None, cpus: Sequence[int] | None, restarts: int
) -> EngineHealth:
    """The ``health`` payload while the engine process is not running (``death``: the
    last ``death_record``, None when it never ran or was stopped)."""
    death = death or {}
    return EngineHealth(
        state="down",
        level="bad",
        message=death.get("message", "the engine process is not running"),
        cpus=list(cpus or ()),
        engine_mode="process",
        pid=death.get("pid"),
        restarts=restarts,
        exitcode=death.get("exitcode"),
        can_restart=True,
    )
