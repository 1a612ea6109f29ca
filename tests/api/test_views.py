"""What a participant may see: its own session only, reduced payloads, never the method.

The views take the runtime's typed payloads (``server.runtime.payloads``); what the
participant receives follows each field's marking (tests/runtime/test_payloads.py)."""

from __future__ import annotations

import json

import msgspec

from server.api._views import (
    full_view,
    participant_snapshot,
    participant_view,
    scoped_snapshot,
)
from server.runtime.payloads import Snapshot, StateFrame, make_event, make_progress, session_info

# A frame as the runtime publishes it on "state".
FRAME_FIELDS = {
    "t_s": 12.5,
    "seq": 40,
    "session_id": "S1",
    "phase": "block",
    "q_r_deg": 11.0,
    "q_f_deg": 10.0,
    "k_nm_rad": 42.0,
    "d_nm_s_rad": 1.2,
    "tau_f_nm": 3.0,
    "tau_ext_nm": -2.0,
    "activations": [0.1, 0.2],
    "emg_rms": [1.0] * 8,
    "target_deg": 20.0,
    "trial_index": 3,
    "block_index": 1,
    "trials_in_block": 40,
    "dwell_progress": 0.5,
    "in_target": True,
    "task_phase": "in_target",
    "instruction": None,
    "cue_deg": None,
    "waiting_for_participant": False,
}
FRAME = StateFrame(**FRAME_FIELDS)
SESSION_FIELDS = {
    "session_id": "S1",
    "t_s": 1.0,
    "phase": "questionnaire",
    "activity": {
        "phase": "questionnaire",
        "block_name": "M free space",
        "questionnaire": "paper",
        "block_index": 1,
        "occasion": 0,
        "step_index": 7,
        "paused": False,
    },
    "plan": [{"kind": "trials", "block_name": "M free space", "method": "M"}],
    "next_step": {"kind": "trials", "block_name": "B free space", "method": "B"},
    "questionnaire": {"id": "paper", "block_index": 1, "occasion": 0, "after_trial": 40},
    "screen": {
        "px_per_deg": 10.0, "px_per_dp": 1.0, "cursor_radius_dp": 8.0, "target_radius_dp": 6.0,
        "axis_limit_deg": 80.0, "targets_deg": [-20, 20],
    },
}  # fmt: skip
SESSION = session_info(SESSION_FIELDS)
FORBIDDEN = (
    "method",
    "M free space",
    "B free space",
    "q_r_deg",
    "k_nm_rad",
    "d_nm_s_rad",
    "tau_f_nm",
    "tau_ext_nm",
    "activations",
    "emg_rms",
    "plan",
)


def _text(obj: object) -> str:
    return json.dumps(obj)


def test_participant_frame_has_cursor_target_only() -> None:
    out = participant_view("S1")("state", FRAME)
    assert out is not None
    assert out["q_f_deg"] == 10.0 and out["target_deg"] == 20.0 and out["dwell_progress"] == 0.5
    for word in FORBIDDEN:
        assert word not in _text(out), word


def test_participant_session_message_hides_block_names_and_plan() -> None:
    out = participant_view("S1")("session", SESSION)
    assert out is not None
    q = out["questionnaire"]
    assert (q["id"], q["block_index"], q["occasion"], q["after_trial"]) == ("paper", 1, 0, 40)
    assert out["screen"]["targets_deg"] == [-20, 20]
    for word in FORBIDDEN:
        assert word not in _text(out), word


def test_participant_sees_no_other_session_and_no_field_events() -> None:
    view = participant_view("S1")
    assert view("state", msgspec.structs.replace(FRAME, session_id="S2")) is None
    assert view("events", make_event("field_on", 1.0, "S1", {})) is None
    assert view("events", make_event("training_done", 1.0, "S1", {"method": "M"})) is None
    ok = view("events", make_event("success", 1.0, "S1", {"x": 1}, trial_index=2))
    assert ok is not None and ok["kind"] == "success" and ok["trial_index"] == 2
    assert "x" not in ok
    assert view("progress", make_progress("training", "S1", {"method": "B"})) is None


def test_participant_snapshot() -> None:
    fields = msgspec.structs.asdict(SESSION)
    snap = Snapshot(**fields, open=True, state=FRAME, faults={"x": 1})
    out = participant_snapshot(snap, "S1")
    assert out["open"] and out["state"]["q_f_deg"] == 10.0 and "faults" not in out
    for word in FORBIDDEN:
        assert word not in _text(out), word
    other = participant_snapshot(msgspec.structs.replace(snap, session_id="S2"), "S1")
    assert other["open"] is False and other["state"] is None


def test_full_and_scoped_views() -> None:
    assert full_view(None)("state", FRAME) == FRAME.to_wire()
    assert full_view(None)("state", FRAME)["k_nm_rad"] == 42.0  # staff see the controller
    assert full_view("S2")("state", FRAME) is None
    snap = Snapshot(open=True, session_id="S1")
    assert scoped_snapshot(snap, "S2")["open"] is False
    assert scoped_snapshot(snap, None)["session_id"] == "S1"
