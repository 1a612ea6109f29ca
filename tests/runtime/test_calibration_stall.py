"""A source that stalls during the calibration: the contraction is measured again.

demo.toml: contractions flexion, extension; rest 1 s, contraction 2 s. The stall
timeout is 0.5 s (EngineConfig.stall_timeout_s), the feature step 40 ms.
"""

from __future__ import annotations

from typing import Any

from tests.runtime._doubles import SineSource


def _calibrating(rig: Any) -> SineSource:
    rig.cmd(type="create_session", participant_code="P32", protocol="demo.toml")
    rig.cmd(type="select_source", kind="virtual", settings={})
    rig.run(0.5)
    rig.cmd(type="start_calibration")
    return rig.sources[-1]


def _kinds(rig: Any) -> list[str]:
    return [e["kind"] for e in rig.rec.of("events") if "contraction" in e["kind"]]


def test_a_stall_inside_a_contraction_restarts_it_and_the_calibration_completes(rig) -> None:
    src = _calibrating(rig)
    rig.run(1.5)  # rest (1 s), then half a second of flexion
    assert _kinds(rig) == ["contraction_start"]
    src.stalled = True
    rig.run(1.0)  # detected 0.5 s after the last sample, inside the contraction
    (aborted,) = rig.rec.of("events", "contraction_aborted")
    assert (aborted["contraction"], aborted["reason"]) == ("flexion", "source_stalled")
    rig.run(3.0)  # still stalled: the rest is held, no contraction starts
    assert _kinds(rig) == ["contraction_start", "contraction_aborted"]
    assert rig.runner.activity.phase == "calibration"
    src.stalled = False
    rig.run_until(lambda: rig.rec.of("events", "calibration_done"), 20)
    assert _kinds(rig) == [
        "contraction_start", "contraction_aborted",  # flexion, stalled
        "contraction_start", "contraction_end",  # flexion again
        "contraction_start", "contraction_end",  # extension
    ]  # fmt: skip
    assert not rig.rec.of("events", "calibration_failed")
    # Flexion's maximum comes from its second, whole contraction.
    (done,) = rig.rec.of("events", "calibration_done")
    assert all(v > 0 for v in done["normalizer"]["max_per_channel"])
