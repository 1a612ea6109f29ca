"""The server decides what may happen next: ``allowed_commands`` in every snapshot and
the same rule refusing the command before anything starts (issue 14, defect 6)."""

from __future__ import annotations

from typing import Any

from server.runtime import parse_command
from server.runtime._allowed import BlockFacts, SessionFacts, allowed_commands, refusal
from tests.runtime.conftest import Rig


def _entry(snap: dict, command: str, **args: Any) -> dict:
    (e,) = [e for e in snap["allowed_commands"] if e["command"] == command and e["args"] == args]
    return e


def _send(rig: Rig, entry: dict) -> Any:
    return rig.cmd(ok=False, type=entry["command"], **entry["args"])


def test_train_without_training_data_is_refused_in_words(rig) -> None:
    rig.cmd(type="create_session", participant_code="P01", protocol="demo.toml")
    rig.cmd(type="select_source", kind="virtual", settings={})
    snap = rig.engine.snapshot()
    for method in ("M", "B"):
        e = _entry(snap, "train", method=method)
        assert e["allowed"] is False
        assert "Record the training data first" in e["reason"]
        res = _send(rig, e)
        assert res.message == e["reason"]
        assert "/" not in res.message and "Error" not in res.message
    assert rig.trainer.calls == []  # nothing started
    assert rig.phase == "ready"


def test_every_refusal_in_the_snapshot_is_what_the_handler_says(rig) -> None:
    rig.cmd(type="create_session", participant_code="P01", protocol="demo.toml")
    snap = rig.engine.snapshot()
    refused = [e for e in snap["allowed_commands"] if not e["allowed"]]
    assert {e["command"] for e in refused} >= {"signal_check", "train", "start_block", "pause"}
    for e in refused:
        if e["command"] in ("create_session", "open_session"):
            continue
        res = _send(rig, e)
        assert res.message == e["reason"], e


def test_protocol_complete_refuses_prepare_and_blocks(rig) -> None:
    rig.quick_blocks()
    s = rig.runner.session
    s.steps_done.update(step.index for step in s.plan)
    snap = rig.engine.snapshot()
    for cmd in ("start_calibration", "start_acquisition", "next_step"):
        assert _entry(snap, cmd)["reason"] == "The protocol is complete."
    for i in range(len(s.protocol.blocks)):
        e = _entry(snap, "start_block", index=i)
        assert e["allowed"] is False
        assert _send(rig, e).message == e["reason"]
    assert _entry(snap, "train", method="M")["allowed"] is False
    assert _entry(snap, "signal_check")["allowed"] is True


def test_block_numbers_count_from_one(rig) -> None:
    rig.quick_blocks()
    s = rig.runner.session
    s.steps_done.update(st.index for st in s.plan if getattr(st, "block_index", None) == 0)
    res = rig.cmd(ok=False, type="start_block", index=0)
    assert res.message == "Block 1 (familiarisation) is already completed."
    res = rig.cmd(ok=False, type="start_block", index=9)
    assert res.message == "There is no block 10: the protocol has 5 blocks."


def test_switching_the_source_after_calibration_needs_confirmation(rig) -> None:
    rig.cmd(type="create_session", participant_code="P01", protocol="demo.toml")
    rig.cmd(type="select_source", kind="virtual", settings={})
    rig.cmd(type="select_source", kind="keyboard", settings={})  # nothing fitted yet
    rig.cmd(type="select_source", kind="virtual", settings={})
    rig.cmd(type="start_calibration")
    rig.run_until(lambda: rig.phase == "ready", 10)
    e = _entry(rig.engine.snapshot(), "select_source")
    assert e["allowed"] is True and "calibrated with the virtual source" in e["warning"]
    res = rig.cmd(ok=False, type="select_source", kind="keyboard", settings={})
    assert res.message == e["warning"]
    assert rig.runner.session.source_kind == "virtual"
    rig.cmd(type="select_source", kind="keyboard", settings={}, confirm=True)
    assert rig.runner.session.source_kind == "keyboard"


def test_rules_are_a_pure_function_of_the_facts() -> None:
    blocks = (BlockFacts(0, "free", "M", completed=False, model_normalizer=True),)
    base = SessionFacts(open=True, source="virtual", calibrated=True, blocks=blocks)
    block = parse_command({"type": "start_block", "index": 0})
    assert refusal(base, block) == "Train M first: Block 1 (free) uses the M model."
    trained = SessionFacts(
        open=True, source="virtual", calibrated=True, blocks=blocks, models=frozenset("M")
    )
    assert refusal(trained, block) is None
    running = SessionFacts(
        open=True, source="virtual", models=frozenset("M"), blocks=blocks, activity="block"
    )
    assert refusal(running, block) == "The block is running: abort it first."
    assert refusal(running, parse_command({"type": "abort_and_repeat"})) is not None
    assert allowed_commands(running) == allowed_commands(running)  # no hidden state
    closed = allowed_commands(SessionFacts(open=False))
    assert {e["command"] for e in closed if e["allowed"]} == {"create_session", "open_session"}
