"""Clinician JSON API: engine state, commands, sessions, participants, protocols.

Every route needs a logged-in clinician; every state-changing one also the
session's CSRF token in the ``X-CSRF-Token`` header. Commands are checked
against the runtime's role table (``is_allowed``) here and again in the engine.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body, HTTPException
from fastapi.responses import JSONResponse, Response
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool

from server.api._deps import Clinician, ClinicianWrite, SessionId, Svc
from server.api._strictjson import json_response
from server.runtime.commands import Command, CommandResult, Role, is_allowed
from server.runtime.ports import SessionSummary
from server.storage import (
    ParticipantExistsError,
    SessionIdError,
    SessionNotFoundError,
    validate_participant_code,
)

router = APIRouter(prefix="/api", tags=["clinician"])


@router.get("/state", response_model=dict[str, Any])
def state(svc: Svc, _: Clinician) -> Response:
    """The engine's full snapshot (what a reconnecting dashboard receives first)."""
    return json_response(svc.engine.snapshot(None))


@router.get("/stats", response_model=dict[str, Any])
def stats(svc: Svc, _: Clinician) -> Response:
    """Loop timing, publisher and websocket counters."""
    engine_stats = getattr(svc.engine, "stats", None)
    return json_response(
        {"engine": engine_stats() if callable(engine_stats) else {}, "hub": svc.hub.stats()}
    )


@router.post("/commands", responses={403: {}, 409: {}})
async def command(
    svc: Svc, _: ClinicianWrite, cmd: Annotated[Command, Body(discriminator="type")]
) -> CommandResult:
    """Send one command to the engine as the clinician (409 with the reason if refused)."""
    if not is_allowed(Role.CLINICIAN, cmd.type):
        raise HTTPException(403, f"role clinician may not send {cmd.type}")
    result: CommandResult = await run_in_threadpool(svc.engine.handle, cmd, Role.CLINICIAN)
    if not result.ok:
        return JSONResponse(result.model_dump(mode="json"), status_code=409)  # type: ignore[return-value]
    return result


@router.get("/sessions")
def sessions(svc: Svc, _: Clinician) -> list[SessionSummary]:
    """Every session under the data root, newest first; the open one has its phase."""
    rows = svc.engine.sessions()
    return sorted(rows, key=lambda s: s.created_utc, reverse=True)


def _open_store(svc: Svc, session_id: str) -> Any:
    try:
        return svc.data_root.open_session(session_id)
    except SessionNotFoundError:
        raise HTTPException(404, f"no session {session_id}") from None
    except SessionIdError as exc:
        raise HTTPException(400, str(exc)) from None


def _trial_dict(t: Any) -> dict[str, Any]:
    return {
        "block_index": t.block_index,
        "trial_index": t.trial_index,
        "attempt": t.attempt,
        "outcome": t.outcome,
        "start_t_s": t.start_t_s,
        "end_t_s": t.end_t_s,
        "method": t.method,
        "condition": t.condition,
        "target_rad": t.target_rad,
        "measures": t.measures,
    }


@router.get("/sessions/{session_id}", response_model=dict[str, Any])
def session_detail(svc: Svc, _: Clinician, session_id: SessionId) -> Response:
    """Metadata, block progress, answers count and whether a report exists."""
    store = _open_store(svc, session_id)
    meta = store.meta()
    protocol = store.protocol() or {}
    detail = {
        "channels": protocol.get("channels"),
        "n_channels": (protocol.get("emg") or {}).get("n_channels"),
        "session_id": session_id,
        "participant_code": store.participant_code,
        "created_utc": meta.get("created_utc"),
        "protocol_file": meta.get("protocol_file"),
        "blocks": [
            {
                "block_index": b.block_index,
                "status": b.status,
                "name": b.name,
                "method": b.method,
                "condition": b.condition,
                "n_trials": b.n_trials,
                "wall_utc": b.wall_utc,
            }
            for b in store.blocks()
        ],
        "n_trials": len(store.trials()),
        "n_answers": len(store.answers()),
        "report": (store.folder / "report.html").is_file(),
    }
    return json_response(detail)


@router.get("/sessions/{session_id}/trials", response_model=list[dict[str, Any]])
def session_trials(svc: Svc, _: Clinician, session_id: SessionId) -> Response:
    """Finished trials of the session, in the order they ended."""
    return json_response([_trial_dict(t) for t in _open_store(svc, session_id).trials()])


class ParticipantIn(BaseModel):
    code: str = Field(min_length=1, max_length=32, pattern=r"^[A-Za-z0-9]+$")


@router.get("/participants")
def participants(svc: Svc, _: Clinician) -> list[dict[str, Any]]:
    """Pseudonymous participant codes and their sessions (no identifying details)."""
    by_code: dict[str, list[str]] = {c: [] for c in svc.data_root.participants()}
    for s in svc.data_root.list_sessions():
        by_code.setdefault(s.participant_code, []).append(s.session_id)
    return [{"code": c, "sessions": sorted(v)} for c, v in sorted(by_code.items())]


@router.post("/participants", status_code=201, responses={409: {}})
def add_participant(svc: Svc, _: ClinicianWrite, body: ParticipantIn) -> dict[str, Any]:
    """Register a pseudonymous participant code."""
    try:
        code = validate_participant_code(body.code)
        svc.data_root.add_participant(code)
    except ParticipantExistsError as exc:
        raise HTTPException(409, str(exc)) from None
    except SessionIdError as exc:
        raise HTTPException(422, str(exc)) from None
    return {"code": code, "sessions": []}


@router.get("/protocols")
def protocols(svc: Svc, _: Clinician) -> list[str]:
    """Protocol files a session can be created with."""
    folder = svc.settings.protocols_dir
    names = [] if not folder.is_dir() else sorted(p.name for p in folder.glob("*.toml"))
    # Questionnaire and bounds files live there too but are not protocols.
    return [n for n in names if not n.startswith(("questionnaire", "mtu_"))]
