"""Typed live payloads: every field is classified, the participant's view is derived
from that marking, and nothing in it tells which method (M or B) runs."""

from __future__ import annotations

import inspect
import json
import math
import re
import typing
from pathlib import Path
from typing import Annotated, Any

import msgspec
import numpy as np
import pytest

import server.task as task
from server.runtime import Role
from server.runtime import payloads as pl
from server.runtime.payloads import (
    EVENT_KINDS,
    PARTICIPANT,
    STAFF,
    Payload,
    Snapshot,
    StateFrame,
    encode_json,
    make_event,
    make_progress,
    session_info,
)

RUNTIME = Path(__file__).resolve().parents[2] / "server" / "runtime"
# Names that would tell the participant the method or the controller's state.
FORBIDDEN = re.compile(
    r"method|q_r|k_nm|d_nm|tau|activation|plan|block_name|next_step|normaliz|emg|model"
)


def _all_payload_classes() -> list[type[Payload]]:
    out: list[type[Payload]] = []
    todo = list(Payload.__subclasses__())
    while todo:
        cls = todo.pop()
        out.append(cls)
        todo.extend(cls.__subclasses__())
    return out


def test_every_field_of_every_payload_is_classified() -> None:
    classes = _all_payload_classes()
    assert {StateFrame, Snapshot, pl.Event, pl.SessionInfo} <= set(classes)
    for cls in classes:
        hints = typing.get_type_hints(cls, include_extras=True)
        for name in cls.__struct_fields__:
            marks = [
                m for m in getattr(hints[name], "__metadata__", ()) if m in (PARTICIPANT, STAFF)
            ]
            assert len(marks) == 1, f"{cls.__name__}.{name} is not classified"
        assert set(cls.participant_fields) <= set(cls.__struct_fields__)


def test_a_new_unclassified_field_fails() -> None:
    with pytest.raises(TypeError, match=r"Extra\.unmarked: mark the field"):

        class Extra(Payload, kw_only=True):
            shown: Annotated[int, PARTICIPANT] = 0
            unmarked: int = 0

    with pytest.raises(TypeError, match="Unexpected keyword argument 'method'"):
        StateFrame(t_s=0.0, seq=1, session_id="S1", phase="block", method="M")  # type: ignore[call-arg]
    with pytest.raises(msgspec.ValidationError, match="method"):
        session_info({"session_id": "S1", "phase": "block", "method": "M"})


def test_no_participant_field_names_the_method_or_the_controller() -> None:
    for cls in _all_payload_classes():
        if cls.audience is not PARTICIPANT:
            continue
        for name in cls.participant_fields:
            assert not FORBIDDEN.search(name), f"{cls.__name__}.{name} is shown to participants"


def _frame() -> StateFrame:
    return StateFrame(
        t_s=12.5, seq=40, session_id="S1", phase="block", q_r_deg=11.0, q_f_deg=10.0,
        k_nm_rad=42.0, d_nm_s_rad=1.2, tau_f_nm=3.0, tau_ext_nm=-2.0, activations=[0.1, 0.2],
        emg_rms=[1.0] * 8, target_deg=20.0, trial_index=3, block_index=1, dwell_progress=0.5,
        in_target=True, task_phase="in_target",
    )  # fmt: skip


def test_participant_frame_is_the_marked_fields_only() -> None:
    frame = _frame()
    view = frame.participant()
    assert view is not None
    assert set(view) == set(StateFrame.participant_fields)
    assert view["q_f_deg"] == 10.0 and view["target_deg"] == 20.0 and view["trial_index"] == 3
    for hidden in ("q_r_deg", "k_nm_rad", "d_nm_s_rad", "tau_f_nm", "activations", "emg_rms"):
        assert hidden not in view
        assert hidden in frame.to_wire()


def test_snapshot_view_reduces_nested_payloads() -> None:
    info = session_info(
        {
            "session_id": "S1",
            "phase": "questionnaire",
            "activity": {"phase": "questionnaire", "block_name": "M free", "questionnaire": "q"},
            "plan": [{"kind": "trials", "block_name": "M free", "method": "M"}],
            "next_step": {"kind": "trials", "method": "B"},
            "questionnaire": {"id": "q", "block_index": 1, "occasion": 0, "after_trial": 40},
            "screen": {
                "px_per_deg": 10.0, "px_per_dp": 1.0, "cursor_radius_dp": 8.0,
                "target_radius_dp": 6.0, "axis_limit_deg": 80.0, "targets_deg": [-20.0, 20.0],
            },
        }
    )  # fmt: skip
    snap = Snapshot(**msgspec.structs.asdict(info), open=True, state=_frame())
    view = snap.participant()
    assert view is not None
    text = json.dumps(view)
    for word in ("M free", "method", "plan", "next_step", "k_nm_rad", "q_r_deg"):
        assert word not in text, word
    activity = view["activity"]
    assert activity["phase"] == "questionnaire" and activity["questionnaire"] == "q"
    assert set(activity) == set(pl.ActivityInfo.participant_fields)
    assert "block_name" not in activity and "step_index" not in activity
    assert view["questionnaire"]["after_trial"] == 40
    assert view["screen"]["targets_deg"] == [-20.0, 20.0]
    assert view["state"]["q_f_deg"] == 10.0 and "k_nm_rad" not in view["state"]
    assert "M free" in json.dumps(snap.to_wire())  # staff see everything


def _emitted_kinds() -> set[str]:
    """Every event kind the runtime emits: literal ``emit("kind"`` calls, the task's
    event classes, and ``source_<kind>`` of the sources' connection events."""
    kinds: set[str] = set()
    for path in RUNTIME.glob("*.py"):
        kinds |= set(re.findall(r"\.emit\(\s*\"([a-z_]+)\"", path.read_text()))
        kinds |= set(re.findall(r"\"(training_failed|training_aborted)\"", path.read_text()))
    for _, cls in inspect.getmembers(task, inspect.isclass):
        if issubclass(cls, task.TaskEvent) and cls is not task.TaskEvent:
            kinds.add(cls.kind)
    for kind in ("connecting", "connected", "lost", "reconnected", "ended", "stopped", "error"):
        kinds.add(f"source_{kind}")  # server.acquisition's ConnectionEvent kinds
    return kinds - {"event"}


def test_every_emitted_event_kind_is_classified() -> None:
    kinds = _emitted_kinds()
    assert {"trial_start", "field_on", "block_start", "fault"} <= kinds
    missing = sorted(k for k in kinds if k not in EVENT_KINDS)
    assert not missing, f"classify these event kinds in payloads.EVENT_KINDS: {missing}"


def test_events_reach_participants_by_kind() -> None:
    ok = make_event("success", 3.0, "S1", {"elapsed_s": 1.2, "method": "M"}, trial_index=2)
    view = ok.participant()
    assert view is not None and set(view) == set(pl.Event.participant_fields)
    assert view["kind"] == "success" and view["trial_index"] == 2 and "method" not in view
    assert ok.to_wire()["method"] == "M" and ok["elapsed_s"] == 1.2  # staff: detail merged
    assert make_event("field_on", 3.0, "S1", {}).participant() is None
    assert make_event("never_classified", 3.0, "S1", {}).participant() is None


def test_progress_by_kind() -> None:
    acq = make_progress("acquisition", "S1", {"repetition": 2, "of": 5, "can_redo": True})
    view = acq.participant()
    assert view is not None and view["repetition"] == 2 and "can_redo" not in view
    training = make_progress("training", "S1", {"method": "M", "evaluations": 3})
    assert training.participant() is None
    assert training.to_wire() == {
        "kind": "training", "session_id": "S1", "method": "M", "evaluations": 3,
    }  # fmt: skip
    with pytest.raises(TypeError):
        make_progress("calibration", "S1", {"method": "M"})


def test_json_is_strict() -> None:
    frame = StateFrame(t_s=1.0, seq=1, session_id="S1", phase="block", q_f_deg=math.nan)
    doc = json.loads(encode_json(frame))
    assert doc["q_f_deg"] is None
    mixed = {"a": np.float64(1.5), "b": np.arange(3), "c": math.inf, "d": np.int64(4)}
    assert json.loads(encode_json(mixed)) == {"a": 1.5, "b": [0, 1, 2], "c": None, "d": 4}


def test_wire_keeps_the_names_the_pages_read() -> None:
    wire = _frame().to_wire()
    for key in ("t_s", "phase", "q_f_deg", "q_r_deg", "target_deg", "cue_deg", "k_nm_rad"):
        assert key in wire  # web/static/js reads these names
    # A session message without the command list leaves the dashboard's buttons alone
    # (null, not an empty list that would disable every button).
    assert (
        session_info({"session_id": "S1", "phase": "ready"}).to_wire()["allowed_commands"] is None
    )


def test_a_real_block_tells_the_participant_nothing_of_the_method(rig: Any) -> None:
    """Everything the engine publishes during a block of method M, as the participant's
    view derives it: no method, block name, controller state or force-field event."""
    rig.quick_blocks()
    rig.cmd(type="start_block", index=0)
    rig.cmd(type="ready", role=Role.PARTICIPANT)
    rig.run(2.0)
    names = [b.name for b in rig.runner.session.protocol.blocks]
    shown = [(t, p.participant()) for t, p in rig.rec.payloads]
    frames = [v for t, v in shown if t == "state" and v is not None]
    assert frames and any(f["q_f_deg"] is not None for f in frames)  # the task is shown
    text = json.dumps([v for _, v in shown if v is not None])
    for word in ("method", *names, "q_r_deg", "k_nm_rad", "activations", "field_on", "plan"):
        assert word not in text, word
    staff = json.dumps([p.to_wire() for _, p in rig.rec.payloads])
    assert "method" in staff and names[0] in staff and "k_nm_rad" in staff
