"""What each role sees of the live topics (server-side filtering, never the client's).

- clinician: everything.
- observer: everything of the session it follows (read-only; observers are
  researchers, so seeing the method is fine).
- participant: only its own session, and only the fields the runtime's payload types
  mark ``PARTICIPANT`` (``server.runtime.payloads``), so nothing tells which method
  (M or B) runs: no block names, no method, no plan, no model outputs (q_r, K, D,
  torques, activations), no force-field on/off events. There is no allow-list here:
  the marking on each field is the only rule.

A view maps ``(topic, payload)`` to the JSON-ready data to send, or None to send nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

from server.runtime.payloads import JsonDict, Payload, Snapshot

View = Callable[[str, Payload], JsonDict | None]

# What a participant's page gets while its session is not the open one.
EMPTY_SNAPSHOT: JsonDict = {"open": False, "phase": "waiting", "activity": None, "state": None}


def _session_of(payload: Payload) -> object:
    return getattr(payload, "session_id", None)


@lru_cache(maxsize=1024)
def full_view(session_id: str | None = None) -> View:
    """Everything (clinician), or everything of one session (scoped observer)."""

    def view(topic: str, payload: Payload) -> JsonDict | None:
        if session_id is None or _session_of(payload) == session_id:
            return payload.to_wire()
        return None

    return view


@lru_cache(maxsize=1024)
def participant_view(session_id: str) -> View:
    """Only ``session_id``'s data, reduced to the participant-marked fields."""

    def view(topic: str, payload: Payload) -> JsonDict | None:
        if _session_of(payload) != session_id:
            return None
        return payload.participant()

    return view


def _is_session(snapshot: Snapshot, session_id: str) -> bool:
    return snapshot.open and snapshot.session_id == session_id


def participant_snapshot(snapshot: Snapshot, session_id: str) -> JsonDict:
    """The engine's snapshot as the participant of ``session_id`` may see it."""
    if not _is_session(snapshot, session_id):
        return {**EMPTY_SNAPSHOT, "session_id": session_id}
    return snapshot.participant() or {}


def scoped_snapshot(snapshot: Snapshot, session_id: str | None) -> JsonDict:
    """The snapshot for an observer tied to ``session_id`` (None: follows any session)."""
    if session_id is None or _is_session(snapshot, session_id):
        return snapshot.to_wire()
    return {**EMPTY_SNAPSHOT, "session_id": session_id}
