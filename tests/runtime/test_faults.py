"""Faults: a stalled source, a slow or failing publisher, failing controller and storage."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np

from server.runtime import Engine, FakeClock, Role, parse_command
from server.runtime._config import EngineConfig
from tests.runtime._doubles import SineSource
from tests.runtime.conftest import PROTOCOLS, Rig


def _session_with_source(rig: Rig) -> SineSource:
    rig.cmd(type="create_session", participant_code="P10", protocol="demo.toml")
    rig.cmd(type="select_source", kind="virtual", settings={})
    return rig.sources[-1]


def test_stalled_source_is_reported_once_and_recovers(rig) -> None:
    src = _session_with_source(rig)
    rig.run(1.0)
    src.stalled = True
    ticks0 = rig.engine.loop.ticks
    rig.run(2.0)
    stalled = rig.rec.of("events", "source_stalled")
    assert len(stalled) == 1  # reported once, not every tick
    # More than 0.5 s without samples: the first report comes 0.5 s after the last sample.
    faults = [e for e in rig.rec.of("events", "fault") if e["fault"] == "source_stalled"]
    assert len(faults) == 1
    assert rig.engine.snapshot()["state"]["source_stalled"] is True
    # The loop kept its deadlines: every tick of the 2 s ran (250 Hz), none missed.
    assert rig.engine.loop.ticks - ticks0 == 500
    assert rig.engine.loop.missed_deadlines == 0
    src.stalled = False
    rig.run(0.5)
    assert len(rig.rec.of("events", "source_recovered")) == 1
    assert rig.engine.snapshot()["state"]["source_stalled"] is False
    assert rig.engine.faults.counts()["source_stalled"] == 1


def test_stall_timing(rig) -> None:
    src = _session_with_source(rig)
    rig.run(1.0)
    src.stalled = True
    t_stop = rig.runner.session.time(rig.clock.now())
    rig.run(1.0)
    (ev,) = rig.rec.of("events", "source_stalled")
    # Detected on the first tick more than 0.5 s after the last delivered sample
    # (samples every 5 ms, ticks every 4 ms): between 0.5 and 0.5 + 5 + 4 ms later.
    assert 0.5 - 0.005 < ev["t_s"] - t_stop <= 0.5 + 0.009 + 1e-9


class _StuckPublisher:
    def __init__(self) -> None:
        self.release = threading.Event()
        self.entered = threading.Event()
        self.n = 0

    def publish(self, topic: str, payload: dict) -> None:
        self.entered.set()
        self.release.wait(30.0)
        self.n += 1


def test_stuck_publisher_never_delays_the_loop(tmp_path: Path) -> None:
    pub = _StuckPublisher()
    clock = FakeClock()
    cfg = EngineConfig(protocols_dir=PROTOCOLS, synchronous_publish=False)
    engine = Engine(
        cfg, tmp_path / "d", pub, clock, source_factory=lambda k, s, c, d: SineSource(c)
    )
    engine.pump.start()
    try:
        res = engine.handle(
            parse_command(
                {"type": "create_session", "participant_code": "P1", "protocol": "demo.toml"}
            ),
            Role.CLINICIAN,
        )
        assert res.ok
        assert pub.entered.wait(10.0)  # the pump thread is now stuck in publish()
        engine.handle(parse_command({"type": "select_source", "kind": "virtual"}), Role.CLINICIAN)
        engine.run_for(5.0)  # would hang (and time out) if the loop waited on the publisher
        assert engine.loop.ticks == 1250
        counters = engine.pump.counters()
        # 5 s at 60 Hz = 300 frames, all but the newest dropped from the latest-value slot.
        assert counters["state_dropped"] >= 298
        assert engine.ticker.seq >= 299
        # Storage did not depend on the publisher: every sample was queued.
        assert engine.runner.session.frontend.samples_total == 1000  # 5 s at 200 Hz
    finally:
        pub.release.set()
        engine.stop()


def test_failing_publisher_is_counted(tmp_path: Path) -> None:
    class _Failing:
        def publish(self, topic: str, payload: dict) -> None:
            raise RuntimeError("socket gone")

    engine = Engine(
        EngineConfig(protocols_dir=PROTOCOLS, synchronous_publish=True),
        tmp_path / "d",
        _Failing(),
        FakeClock(),
        source_factory=lambda k, s, c, d: SineSource(c),
    )
    engine.handle(
        parse_command(
            {"type": "create_session", "participant_code": "P1", "protocol": "demo.toml"}
        ),
        Role.CLINICIAN,
    )
    engine.handle(parse_command({"type": "select_source", "kind": "virtual"}), Role.CLINICIAN)
    engine.run_for(1.0)
    assert engine.pump.errors > 60  # every frame and event failed ...
    assert engine.loop.tick_errors == 0  # ... and none of it reached the loop
    engine.stop()


def test_controller_exceptions_are_counted_and_the_block_goes_on(rig) -> None:
    rig.quick_blocks()
    rig.cmd(type="start_block", index=0)
    ctrl = rig.controllers[-1]
    ctrl.fail_every = 50
    rig.cmd(type="ready", role=Role.PARTICIPANT)
    steps0 = ctrl.steps
    rig.run(8.0)
    n_steps = ctrl.steps - steps0
    assert n_steps == 8000  # 8 s of 1 ms steps
    assert rig.engine.faults.counts()["controller"] == n_steps // 50
    # Reported rate-limited (first at once, then at most once per second), with counts.
    reports = [e for e in rig.rec.of("events", "fault") if e["fault"] == "controller"]
    assert 1 <= len(reports) <= 9
    assert reports[-1]["count"] <= n_steps // 50
    assert rig.rec.of("events", "trial_end")  # the trial still finished
    assert rig.engine.loop.tick_errors == 0


def test_storage_failure_is_counted_and_the_loop_goes_on(rig) -> None:
    _session_with_source(rig)
    writer = rig.runner.session.writer

    def broken(*args, **kwargs):
        raise OSError("disk full (test)")

    writer.append_samples = broken  # type: ignore[method-assign]
    writer.append_rows = broken  # type: ignore[method-assign]
    writer.append_event = broken  # type: ignore[method-assign]
    ticks0 = rig.engine.loop.ticks
    rig.hand.run(rig.engine, 1.0)
    assert rig.engine.loop.ticks - ticks0 == 250
    assert rig.engine.faults.counts()["storage"] >= 20  # every hand-off (40 ms) failed
    assert rig.engine.loop.tick_errors == 0
    assert rig.rec.last_state is not None  # frames still published


def test_exception_in_activity_is_a_fault(rig) -> None:
    _session_with_source(rig)
    rig.cmd(type="signal_check")
    act = rig.runner.activity

    def boom(ctx):
        raise ZeroDivisionError("activity bug (test)")

    act.on_tick = boom
    rig.hand.run(rig.engine, 0.4)
    assert rig.engine.faults.counts()["activity"] == 100
    assert rig.engine.loop.tick_errors == 0
    assert np.isfinite(rig.rec.last_state["t_s"])
