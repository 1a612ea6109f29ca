"""The engine's views for clients: the snapshot for a (re)connecting client (a closed
one while no session, or another one, is open, else the open session's full state) and
the list of stored sessions."""

from __future__ import annotations

from typing import TYPE_CHECKING

import msgspec

from server.runtime._allowed import SessionFacts, allowed_commands
from server.runtime.payloads import (
    EngineHealth,
    FaultRow,
    LoopInfo,
    ResumeInfo,
    Snapshot,
    StateFrame,
    session_info,
)
from server.runtime.ports import SessionSummary

if TYPE_CHECKING:
    from server.runtime._faults import FaultLog
    from server.runtime._runner import SessionRunner
    from server.storage import DataRoot

__all__ = ["closed_snapshot", "open_snapshot", "session_summaries"]


def closed_snapshot(
    session_id: str | None, loop: LoopInfo, health: EngineHealth | None
) -> Snapshot:
    """No session open (or not ``session_id``): the loop, the health and what may start."""
    return Snapshot(
        open=False, session_id=session_id, phase="idle", loop=loop, health=health,
        allowed_commands=[dict(c) for c in allowed_commands(SessionFacts(open=False))],
    )  # fmt: skip


def open_snapshot(
    runner: SessionRunner,
    *,
    state: StateFrame | None,
    loop: LoopInfo,
    health: EngineHealth | None,
    faults: FaultLog,
    publish: dict[str, int],
) -> Snapshot:
    """The open session's state: ``state`` the last live frame, ``loop`` the loop's
    timing, ``publish`` the pump's counters (call under the engine's live-state lock)."""
    s = runner.session
    rp = s.resume_point
    described = runner.describe()
    info = session_info({"session_id": s.session_id, **described})
    last = s.last_progress
    return Snapshot(
        **msgspec.structs.asdict(info),
        open=True,
        session={**s.describe(), **described},
        progress=None if last is None else last.to_wire(),
        progress_by_kind={k: v.to_wire() for k, v in s.progress.items()},
        state=state,
        recent_events=[e.to_wire() for e in s.recent_events],
        faults=faults.counts(),
        fault_summary=[FaultRow(**row) for row in faults.summary()],
        results={k: dict(v) for k, v in s.results.items()},
        loop=loop,
        health=health,
        publish=publish,
        samples_written=dict(s.samples_written),
        resume_point=None if rp is None else ResumeInfo(
            block_index=rp.block_index, trial_index=rp.trial_index,
            clean_shutdown=rp.clean_shutdown,
        ),
    )  # fmt: skip


def session_summaries(root: DataRoot, runner: SessionRunner | None) -> list[SessionSummary]:
    """Every session under ``root``, the open one (``runner``'s) marked with its phase."""
    open_id = None if runner is None else runner.session.session_id
    return [
        SessionSummary(
            session_id=info.session_id,
            participant_code=info.participant_code,
            created_utc=info.created_utc,
            open=info.session_id == open_id,
            phase=runner.phase if info.session_id == open_id and runner else None,
        )
        for info in root.list_sessions()
    ]
