"""The snapshot's typed parts (fault rows, resume point, publish counters) reach the
pages exactly as the plain dicts they replaced: the same keys in the same order, the
same values (the dashboard reads them by name)."""

from __future__ import annotations

import json
from typing import Any

from server.runtime.payloads import FaultRow, ResumeInfo, encode_json
from server.storage import ResumePoint


def _open(rig: Any) -> None:
    rig.cmd(type="create_session", participant_code="P01", protocol="demo.toml")


def test_fault_rows_on_the_wire_are_the_fault_logs_summary(rig) -> None:
    _open(rig)
    faults = rig.engine.faults
    faults.record("catchup_limited", 10.0, "3 periods late")
    faults.record("catchup_limited", 12.5, "4 periods late")
    faults.record("not_a_known_kind", 11.0, "something")
    snap = rig.engine.snapshot()
    assert all(isinstance(r, FaultRow) for r in snap.fault_summary)
    rows = faults.summary()  # the dicts the snapshot carried before it was typed
    wire = snap.to_wire()["fault_summary"]
    assert wire == rows and [list(r) for r in wire] == [list(r) for r in rows]
    assert json.loads(encode_json(snap))["fault_summary"] == rows
    # the rows themselves, so that a summary that changed along with them still fails
    assert [(r["fault"], r["count"], r["first_t_s"], r["last_t_s"]) for r in wire] == [
        ("catchup_limited", 2, 10.0, 12.5),
        ("not_a_known_kind", 1, 11.0, 11.0),
    ]
    assert wire[0]["message"] == "4 periods late"


def test_the_resume_point_on_the_wire(rig) -> None:
    _open(rig)
    rig.runner.session.resume_point = ResumePoint(
        block_index=1, trial_index=3, interrupted=(), clean_shutdown=False, last_sample_t_s=2.0
    )
    snap = rig.engine.snapshot()
    assert isinstance(snap.resume_point, ResumeInfo)
    wire = json.loads(encode_json(snap))
    assert list(wire["resume_point"].items()) == [
        ("block_index", 1),
        ("trial_index", 3),
        ("clean_shutdown", False),
    ]


def test_no_resume_point_and_the_publish_counters(rig) -> None:
    _open(rig)
    wire = json.loads(encode_json(rig.engine.snapshot()))
    assert wire["resume_point"] is None
    assert set(wire["publish"]) == {"delivered", "state_dropped", "events_dropped", "errors"}
    assert all(isinstance(v, int) for v in wire["publish"].values())


def test_the_participant_sees_none_of_them(rig) -> None:
    _open(rig)
    rig.engine.faults.record("catchup_limited", 10.0, "late")
    shown = rig.engine.snapshot().participant() or {}
    assert not {"fault_summary", "resume_point", "publish"} & set(shown)
