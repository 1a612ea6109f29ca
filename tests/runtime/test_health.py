"""Engine health: the windowed tick p99 and missed deadlines the dashboard shows."""

from __future__ import annotations

import json
import math
from typing import Any

from server.runtime import FakeClock
from server.runtime._health import HealthWindow
from server.runtime._loop import LoopRunner, TickInfo
from server.runtime.payloads import EngineHealth, EngineStats, LoopInfo, encode_json


class _Slow:
    """A tick whose compute time is set per tick (advances the fake clock)."""

    def __init__(self, clock: FakeClock) -> None:
        self.clock = clock
        self.compute_s = 0.2e-3

    def __call__(self, info: TickInfo) -> None:
        self.clock.advance(self.compute_s)


def _loop() -> tuple[FakeClock, _Slow, LoopRunner]:
    clock = FakeClock(t0_s=10.0)
    tick = _Slow(clock)
    return clock, tick, LoopRunner(250.0, tick, clock)


def test_health_window_forgets_a_bad_minute() -> None:
    clock, tick, loop = _loop()
    health = HealthWindow(loop, window_s=60.0)
    loop.run(250)  # 1 s of fast ticks
    p = health.sample(clock.now())
    assert p["level"] == "ok" and p["missed_deadlines"] == 0
    assert p["ticks"] == 250
    assert p["tick_p99_s"] is not None and math.isclose(p["tick_p99_s"], 0.2e-3, abs_tol=10e-6)
    # Ten slow ticks (9 ms each, i.e. two deadlines missed after each) in the next second.
    tick.compute_s = 9e-3
    loop.run(10)
    tick.compute_s = 0.2e-3
    loop.run(200)
    p = health.sample(clock.now())
    assert p["level"] == "warn"
    assert p["missed_deadlines"] == loop.missed_deadlines > 0
    assert p["overruns"] == 10
    assert "missed deadlines" in p["message"]
    # Two minutes of good ticks, sampled every second: the bad second leaves the window.
    for _ in range(121):
        loop.run(250)
        p = health.sample(clock.now())
    assert p["missed_deadlines"] == 0 and p["overruns"] == 0
    assert p["level"] == "ok"
    assert 60.0 <= p["window_s"] <= 61.5
    assert p["ticks"] == round(p["window_s"] * 250)
    json.dumps(p.to_wire(), allow_nan=False)  # JSON-ready for the websocket


def test_health_level_from_compute_p99_alone() -> None:
    clock, tick, loop = _loop()
    health = HealthWindow(loop)
    tick.compute_s = 1.5e-3  # over the 1 ms budget, but within the 4 ms period
    loop.run(500)
    p: dict[str, Any] = health.sample(clock.now())
    assert p["missed_deadlines"] == 0
    assert p["tick_p99_s"] >= 1.5e-3
    assert p["level"] == "warn"


def test_health_after_a_statistics_reset_starts_over() -> None:
    clock, tick, loop = _loop()
    health = HealthWindow(loop)
    tick.compute_s = 9e-3
    loop.run(20)
    assert health.sample(clock.now())["missed_deadlines"] > 0
    tick.compute_s = 0.1e-3
    loop.run(1)  # the tick after the slow ones is late (counted before the reset)
    loop.reset_stats()  # the benchmark does this after its warm-up
    loop.run(100)
    p = health.sample(clock.now())
    assert p["ticks"] == 100 and p["missed_deadlines"] == 0 and p["level"] == "ok"


def test_health_without_ticks_is_json_ready() -> None:
    clock, _, loop = _loop()
    p = HealthWindow(loop).sample(clock.now())
    assert p["ticks"] == 0 and p["tick_p99_s"] is None and p["state"] == "stopped"
    json.dumps(p.to_wire(), allow_nan=False)


def test_engine_snapshot_and_stats_carry_health(rig: Any) -> None:
    rig.cmd(type="create_session", participant_code="P01", protocol="demo.toml")
    rig.engine.run_ticks(50)
    payload = rig.engine.health.sample(rig.clock.now())
    snap = rig.engine.snapshot()
    assert snap["health"] == payload.to_wire()
    # Typed inside: the snapshot's health and loop are staff-only Structs.
    assert isinstance(snap.health, EngineHealth) and isinstance(snap.loop, LoopInfo)
    assert snap.loop.ticks == 50 and snap.health.budget is not None
    assert snap.health.participant() is None and snap.loop.participant() is None
    assert "health" not in snap.participant() and "loop" not in snap.participant()
    assert rig.engine.stats()["health"]["ticks"] == 50
    stats = rig.engine.stats()  # typed too, and strict JSON as GET /api/stats sends it
    assert isinstance(stats, EngineStats) and stats.loop is not None
    assert stats.loop.ticks == 50 and stats.relayed is None  # no relay in this process
    assert json.loads(encode_json(stats))["loop"]["ticks"] == 50
