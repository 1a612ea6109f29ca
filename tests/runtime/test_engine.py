"""Engine: roles, storage completeness, reopening after a crash, threads, keyboard input."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from server.features import Normalizer
from server.runtime import (
    ALLOWED_COMMANDS,
    COMMAND_TYPES,
    Engine,
    FakeClock,
    MonotonicClock,
    Role,
    parse_command,
)
from server.runtime._config import EngineConfig
from server.storage import DataRoot
from tests.runtime._doubles import Recorder, SineSource
from tests.runtime.conftest import PROTOCOLS, Rig

# One valid instance of every command (fields as the API would send them).
EXAMPLES: dict[str, dict[str, Any]] = {
    "create_session": {"participant_code": "P7", "protocol": "demo.toml"},
    "open_session": {"session_id": "P7-x"},
    "select_source": {"kind": "virtual", "settings": {}},
    "signal_check": {},
    "start_calibration": {},
    "start_acquisition": {},
    "redo_repetition": {},
    "train": {"method": "M"},
    "start_block": {"index": 0},
    "pause": {},
    "resume": {},
    "abort": {},
    "next_step": {},
    "ready": {},
    "decline_questionnaire": {"questionnaire_id": "paper", "occasion": 0},
    "skip_questionnaire": {"reason": "participant tired"},
    "abort_and_repeat": {"confirm": True},
    "report": {},
    "task_shown": {"trial": 0},
    "screen_report": {
        "width_px": 1280,
        "height_px": 800,
        "px_per_deg": 7.5,
        "scale": 0.75,
        "targets_visible": True,
    },
}


@pytest.mark.parametrize("role", list(Role))
@pytest.mark.parametrize("kind", COMMAND_TYPES)
def test_role_matrix(rig, role: Role, kind: str) -> None:
    res = rig.engine.handle(parse_command({"type": kind, **EXAMPLES[kind]}), role)
    if kind in ALLOWED_COMMANDS[role]:
        # allowed: it may still fail for another reason, but never for the role
        assert "may not send" not in res.message
    else:
        assert res.ok is False
        assert res.message == f"role {role.value} may not send {kind}"


def test_role_table() -> None:
    assert ALLOWED_COMMANDS[Role.OBSERVER] == frozenset()
    participant = frozenset({"ready", "decline_questionnaire", "task_shown", "screen_report"})
    assert ALLOWED_COMMANDS[Role.PARTICIPANT] == participant
    assert ALLOWED_COMMANDS[Role.CLINICIAN] == frozenset(COMMAND_TYPES) - participant
    assert set(EXAMPLES) == set(COMMAND_TYPES)


def test_storage_receives_every_sample(rig) -> None:
    rig.quick_blocks()
    rig.cmd(type="start_block", index=0)
    rig.cmd(type="ready", role=Role.PARTICIPANT)
    rig.run(3.0)
    s = rig.runner.session
    steps_in_block = rig.controllers[-1].steps
    delivered = s.frontend.samples_total
    rows_features = s.frontend.features.n_seen
    rig.engine.stop()
    store = DataRoot(rig.engine.data_root.path).open_session(s.session_id)
    t_emg, emg = store.read_stream("emg")
    # Every raw sample the source delivered is stored, in order, once.
    assert store.stream_rows("emg") == delivered == rows_features
    assert (t_emg[1:] > t_emg[:-1]).all()
    assert set(emg) == {f"emg_{i}" for i in range(8)}
    # The sine source delivers 200 samples per second since the source was selected:
    # n samples span (n - 1) / 200 s, none missing.
    assert delivered == round(200 * (t_emg[-1] - t_emg[0])) + 1
    # One state row per simulated 1 ms step of the block, at 1 ms spacing.
    t_state, _ = store.read_stream("state")
    assert store.stream_rows("state") == steps_in_block
    assert (abs(t_state[1:] - t_state[:-1] - 1e-3) < 1e-9).all()
    # Features: one raw RMS row per 40 ms step (8 samples) after the first 160 ms window.
    n_rms = store.stream_rows("rms")
    assert n_rms == (delivered - 32) // 8 + 1
    # Normalised features only after calibration: fewer rows than raw ones.
    assert 0 < store.stream_rows("features") < n_rms


def test_reopen_after_crash_resumes_at_the_interrupted_trial(tmp_path: Path) -> None:
    rig = Rig(tmp_path)
    rig.setup_until_blocks()
    rig.cmd(type="start_block", index=0)
    rig.cmd(type="ready", role=Role.PARTICIPANT)
    rig.run_until(lambda: len(rig.rec.of("events", "trial_end")) == 2, 20)
    rig.run(1.5)  # trial 2 under way
    s = rig.runner.session
    sid = s.session_id
    s.flush_rows()
    s.writer.flush()  # what a killed process would have committed by now
    # "Crash": the engine is abandoned without stop(); a new one opens the session.
    rig2 = Rig(tmp_path)
    rig2.cmd(type="open_session", session_id=sid)
    r2 = rig2.runner
    assert r2.session.normalizer == s.normalizer
    assert sorted(r2.session.models) == ["B", "M"]
    assert r2.session.resume_point.block_index == 0
    assert r2.session.resume_point.trial_index == 2
    assert r2.session.resume_point.clean_shutdown is False
    assert r2.session.t_offset_s > s.t_sim_s  # session time keeps increasing
    # Plan steps done before the crash are known; the block is next.
    assert r2.next_step().kind == "trials"
    rig2.cmd(type="select_source", kind="virtual", settings={})
    rig2.cmd(type="next_step")
    assert rig2.phase == "block"  # resumed: no instructions wait
    rig2.run_until(lambda: rig2.phase != "block", 30)
    rig2.engine.stop()
    store = DataRoot(tmp_path / "data").open_session(sid)
    rows = [(t.trial_index, t.outcome) for t in store.trials()]
    assert rows == [
        (0, "success"),
        (1, "success"),
        (2, "interrupted"),
        (2, "success"),
        (3, "success"),
    ]
    assert [b.status for b in store.blocks()] == ["started", "interrupted", "resumed", "completed"]


def test_sessions_and_snapshot(rig) -> None:
    assert rig.engine.sessions() == []
    assert rig.engine.snapshot()["open"] is False
    rig.cmd(type="create_session", participant_code="P08", protocol="demo.toml")
    sid = rig.runner.session.session_id
    rig.cmd(type="select_source", kind="virtual", settings={})
    rig.run(0.5)
    (entry,) = rig.engine.sessions()
    assert entry.session_id == sid and entry.open and entry.phase == "ready"
    snap = rig.engine.snapshot(sid)
    assert snap["session"]["session_id"] == sid
    assert snap["phase"] == "ready"
    assert snap["state"]["seq"] == rig.rec.last_state["seq"]
    assert len(snap["state"]["emg_rms"]) == 8
    assert snap["next_step"]["kind"] == "signal_check"
    assert rig.engine.snapshot("other")["open"] is False
    res = rig.cmd(type="pause", session_id="other", ok=False)
    assert "not the open session" in res.message


def test_keyboard_source_takes_virtual_input(rig) -> None:
    rig.cmd(type="create_session", participant_code="P09", protocol="demo.toml")
    sid = rig.runner.session.session_id
    rig.cmd(type="select_source", kind="keyboard", settings={"seed": 3})
    msg = {"type": "virtual_emg", "wrist": 1.0, "cocontraction": 0.0}
    for i in range(1, 51):
        assert rig.engine.virtual_input(sid, {**msg, "seq": i})
        rig.engine.run_ticks(5)
    assert rig.engine.virtual_input(sid, {**msg, "seq": 1}) is False  # stale seq
    with pytest.raises(ValueError, match="wrist"):
        rig.engine.virtual_input(sid, {**msg, "wrist": 3.0, "seq": 99})
    with pytest.raises(ValueError, match="not open"):
        rig.engine.virtual_input("nope", {**msg, "seq": 100})
    rms = rig.rec.last_state["emg_rms"]
    assert rms[7] > 3 * rms[0]  # the flexor (channel 8) is driven


def test_threaded_engine_with_real_clock(tmp_path: Path) -> None:
    got_frame = threading.Event()

    class _Pub(Recorder):
        def publish(self, topic: str, payload: dict) -> None:
            super().publish(topic, payload)
            if topic == "state" and payload["emg_rms"]:
                got_frame.set()

    engine = Engine(
        EngineConfig(protocols_dir=PROTOCOLS),
        tmp_path / "d",
        _Pub(),
        MonotonicClock(),
        source_factory=lambda k, s, c, d: SineSource(c),
    )
    engine.start()
    try:
        res = engine.handle(
            parse_command(
                {"type": "create_session", "participant_code": "P1", "protocol": "demo.toml"}
            ),
            Role.CLINICIAN,
        )
        assert res.ok, res.message
        assert engine.handle(
            parse_command({"type": "select_source", "kind": "virtual"}), Role.CLINICIAN
        ).ok
        assert got_frame.wait(10.0)
        assert engine.loop.running
    finally:
        engine.stop()
    assert not engine.loop.running
    assert engine.runner is None


def test_config_validation() -> None:
    with pytest.raises(ValueError, match="tick_hz"):
        EngineConfig(tick_hz=300.0)
    cfg = EngineConfig.from_settings({"tick_hz": 500.0, "protocols_dir": "x", "unknown": 1})
    assert cfg.steps_per_tick == 2
    assert cfg.protocols_dir == Path("x")
    assert EngineConfig.from_settings(None).steps_per_tick == 4


def test_block_uses_its_models_normaliser(rig) -> None:
    rig.quick_blocks()
    s = rig.runner.session
    s.models["M"]["normalizer"] = Normalizer(max_per_channel=(100.0,) * 8).model_dump(mode="json")
    rig.cmd(type="start_block", index=0)
    rig.cmd(type="ready", role=Role.PARTICIPANT)
    t_block = s.t_sim_s
    rig.run(1.0)
    rig.engine.stop()
    store = DataRoot(rig.engine.data_root.path).open_session(s.session_id)
    t_raw, raw = store.read_stream("rms", t0=t_block)
    t_norm, norm = store.read_stream("features", t0=t_block)
    assert len(t_raw) == len(t_norm) > 20
    # Features of the block are the raw RMS over the model's maxima (100), clipped to
    # [floor, 1] (Normalizer.apply), not over the calibration's.
    for i in (0, 3, 7):
        expected = np.clip(raw[f"rms_{i}"] / 100.0, 0.005, 1.0)
        assert np.allclose(norm[f"rms_{i}"], expected, rtol=1e-12)
    with pytest.raises(AssertionError):
        cal = np.clip(raw["rms_7"] / s.normalizer.max_per_channel[7], 0.005, 1.0)
        assert np.allclose(norm["rms_7"], cal)


def test_virtual_participant_sees_the_screen(tmp_path: Path) -> None:
    # The real virtual participant (server.participants) through the default factory.
    from server.participants import ScreenView

    rec = Recorder()
    engine = Engine(
        EngineConfig(protocols_dir=PROTOCOLS, synchronous_publish=True),
        tmp_path / "d",
        rec,
        FakeClock(),
    )
    clinician = Role.CLINICIAN
    create = {"type": "create_session", "participant_code": "V1", "protocol": "demo.toml"}
    assert engine.handle(parse_command(create), clinician).ok
    res = engine.handle(
        parse_command({"type": "select_source", "kind": "virtual", "settings": {"seed": 2}}),
        clinician,
    )
    assert res.ok, res.message
    assert engine.handle(parse_command({"type": "start_calibration"}), clinician).ok
    engine.run_for(1.5)  # demo.toml: 1 s rest, then "flexion"
    source = engine.runner.session.frontend.source
    view = source._screen()
    assert isinstance(view, ScreenView)
    assert view.instruction == "flexion" == rec.last_state["instruction"]
    assert view.cursor_rad is None and view.target_rad is None
    assert rec.last_state["emg_rms"] and max(rec.last_state["emg_rms"]) > 0
    engine.stop()
