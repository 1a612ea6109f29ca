"""A source that stalls during the calibration: a contraction whose samples were lost is
measured again; one whose samples only came late is not.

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
    rig.run(1.0)  # stalled (0.5 s): the contraction waits for the rows still to come
    assert _kinds(rig) == ["contraction_start"]
    rig.run(1.5)  # no rows for longer than a contraction: not kept contracting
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


def test_samples_lost_for_less_than_a_contraction_restart_it_when_they_return(rig) -> None:
    """The rows' times show the gap (0.8 s > the 0.5 s stall timeout) once samples flow."""
    src = _calibrating(rig)
    rig.run(1.5)
    src.stalled = True
    rig.run(0.8)
    assert _kinds(rig) == ["contraction_start"]  # no rows yet: nothing to judge
    src.stalled = False  # the features' window refills after the gap, then rows come
    rig.run_until(lambda: rig.rec.of("events", "contraction_aborted"), 2)
    (aborted,) = rig.rec.of("events", "contraction_aborted")
    assert (aborted["contraction"], aborted["reason"]) == ("flexion", "source_stalled")
    rig.run_until(lambda: rig.rec.of("events", "calibration_done"), 20)
    assert _kinds(rig)[-4:] == [
        "contraction_start", "contraction_end", "contraction_start", "contraction_end",
    ]  # fmt: skip


def test_samples_that_come_late_but_whole_complete_the_contraction(rig) -> None:
    """A reader starved for 0.7 s at a time (longer than the stall timeout), again and
    again: every sample arrives with its own time, so nothing is measured again. Before,
    each stall restarted the contraction, and a busy machine never finished the
    calibration (the browser suite's 30 s waits under load)."""
    src = _calibrating(rig)
    rig.run(1.2)  # 0.2 s into flexion
    for _ in range(5):  # both contractions (2 s each) are crossed by holds
        src.held = True
        rig.run(0.7)
        src.held = False
        rig.run(0.3)
    rig.run_until(lambda: rig.rec.of("events", "calibration_done"), 20)
    assert _kinds(rig) == ["contraction_start", "contraction_end"] * 2
    assert rig.rec.of("events", "source_stalled")  # the stalls were seen, and waited out
    (done,) = rig.rec.of("events", "calibration_done")
    assert all(v > 0 for v in done["normalizer"]["max_per_channel"])
    # Each contraction's rows cover its 2 s at the 40 ms feature step (50 rows), as
    # without holds: late rows count, and the end waited for them.
    starts = [e["t_s"] for e in rig.rec.of("events", "contraction_start")]
    ends = [e["t_s"] for e in rig.rec.of("events", "contraction_end")]
    assert all(e - b >= 2.0 - 1e-9 for b, e in zip(starts, ends, strict=True))
