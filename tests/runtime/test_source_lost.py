"""A dropped participant socket during a running trial (keyboard/mouse source; issue
14: reloads and dropped sockets in every phase, a trial included). The page's messages
stop, the source is lost and the cursor no longer follows the participant: the block
pauses by itself, the running trial is closed as aborted (reason "source_lost") and
repeated, and the block resumes by itself once the page's messages arrive again.
Fake clock."""

from __future__ import annotations

import numpy as np

from server.runtime import Role
from tests.runtime.conftest import Rig


def _feed(rig: Rig, seconds: float, *, send: bool) -> None:
    """Run the loop; with ``send`` the page sends a virtual_emg message every tick."""
    sid = rig.runner.session.session_id
    for _ in range(round(seconds * rig.engine.config.tick_hz)):
        if send:
            rig.seq += 1
            rig.engine.virtual_input(
                sid, {"type": "virtual_emg", "wrist": 0.0, "cocontraction": 0.0, "seq": rig.seq}
            )
        rig.engine.run_ticks(1)


def test_a_socket_dropped_mid_trial_pauses_the_block_and_repeats_the_trial(rig) -> None:
    rig.quick_blocks()
    rig.cmd(type="select_source", kind="keyboard", settings={}, confirm=True)
    rig.seq = 0
    rig.cmd(type="start_block", index=0)
    _feed(rig, 0.1, send=True)
    rig.cmd(type="ready", role=Role.PARTICIPANT)
    rig.cmd(type="task_shown", trial=0, role=Role.PARTICIPANT)
    _feed(rig, 0.2, send=True)
    (start,) = rig.rec.of("events", "trial_start")
    assert start["trial_index"] == 0
    _feed(rig, 1.0, send=False)  # the socket dropped: no message for 1 s (timeout 0.5 s)
    (lost,) = rig.rec.of("events", "source_lost")
    assert lost["source"] == "keyboard"
    (paused,) = rig.rec.of("events", "paused")
    assert paused["reason"] == "source_lost"
    (aborted,) = rig.rec.of("events", "trial_aborted")
    assert aborted["trial_index"] == 0 and aborted["reason"] == "source_lost"
    assert rig.engine.snapshot()["phase"] == "paused"
    assert rig.rec.of("session")[-1]["phase"] == "paused"  # every page is told at once
    assert len(rig.rec.of("events", "trial_start")) == 1  # nothing starts while lost
    _feed(rig, 0.2, send=True)  # the page reconnected and sends again
    (resumed,) = rig.rec.of("events", "resumed")
    assert resumed["by"] == "source"
    again = rig.rec.of("events", "trial_start")
    assert [e["trial_index"] for e in again] == [0, 0]  # the same trial, a new attempt
    rig.runner.session.writer.flush()
    rows = rig.runner.session.store.trials()
    assert [(r.trial_index, r.outcome) for r in rows][:1] == [(0, "aborted")]
    # The return of the source must not cost a tick: the pause and the resume are at the
    # tick's first step, so the task never sees a time before its last one (it raised
    # "t_s went backwards" there, an activity fault, and that tick's rows were lost).
    assert "activity" not in rig.runner.session.faults.counts()
    rig.runner.session.flush_rows()
    rig.runner.session.writer.flush()
    t, _ = rig.runner.session.store.read_stream("state")
    assert np.allclose(np.diff(t), rig.engine.config.step_s)  # every 1 ms step stored


def test_a_clinicians_pause_is_not_ended_by_the_source(rig) -> None:
    rig.quick_blocks()
    rig.cmd(type="select_source", kind="keyboard", settings={}, confirm=True)
    rig.seq = 0
    rig.cmd(type="start_block", index=0)
    _feed(rig, 0.1, send=True)
    rig.cmd(type="ready", role=Role.PARTICIPANT)
    rig.cmd(type="task_shown", trial=0, role=Role.PARTICIPANT)
    _feed(rig, 0.2, send=True)
    rig.cmd(type="pause")
    _feed(rig, 1.0, send=False)
    _feed(rig, 0.2, send=True)
    (paused,) = rig.rec.of("events", "paused")
    assert paused["reason"] == "clinician"
    assert rig.rec.of("events", "resumed") == [] and rig.rec.of("events", "trial_aborted") == []
    assert rig.engine.snapshot()["phase"] == "paused"
