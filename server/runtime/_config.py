"""Engine configuration: rates, budgets and folders, with the reasons for the defaults.

Rates (measured, docs/runtime.md):
- ``step_s`` = 1 ms: the fixed simulation step of the intent model, controller and
  plant (DESIGN §3.3: the stiff MTU integrator is stable at 1 ms).
- ``tick_hz`` = 250 with 4 steps per tick: the simulation is not coupled to hardware,
  so computing 4 ms of it at once costs no fidelity; a 4 ms period makes a missed
  deadline need a 4 ms wake-up delay (the benchmark shows the GIL and the OS deliver
  wake-ups within ~1-2 ms at p99 under load, and occasionally above 1 ms: at 1 kHz
  those would be missed deadlines), and it wakes the thread 4x less often, which
  leaves the GIL to the web server. The latency cost (<= 4 ms) is small next to the
  40 ms feature step and the 16.7 ms frame period.
- ``publish_hz`` = 60 (DESIGN: websockets 60 Hz), ``scene_hz`` = 30 (viser).
- ``flush_s`` = 40 ms of session time between hand-offs of buffered samples to the
  writer: with the writer's 50 ms commits a killed server loses at most ~100 ms
  (DESIGN §4). A headless engine on a fake clock (the in-silico study) runs at 50-100x
  real time, so it hands off every 0.5 s of session time (< 10 ms of wall time) and
  saves ~5 % of its loop.
- ``records_wake`` = True: every durable record (event, trial, answer) wakes the
  storage writer and is committed at once. A headless engine sets it False: its records
  ride the writer's next 50 ms commit instead (still inside DESIGN §4's ~100 ms), so a
  fast run commits per interval, not per burst of events (about 70 % fewer commits,
  15-20 % less writer CPU in ``bench demo``). A caller that waits for a record still
  wakes the writer.
- ``write_mode`` = "live": the writer's SQLite settings of DESIGN §4 (WAL, NORMAL for
  samples, FULL for records, 50 ms commits). A headless engine sets "insilico" (a
  rollback journal, no fsync, 200 ms commits; ``server.storage``'s ``INSILICO_WRITES``):
  a crashed in-silico task is rerun and continues from what was committed, and a file
  a power cut spoiled is simulated again, so it needs no power-cut durability; the
  stored rows are the same (docs/storage.md).
- the EMG source is read every ``reader_period_s`` = 5 ms (one Myo sample at 200 Hz)
  on a reader thread, so the device read, quality stage and feature filters (about
  as costly as the four controller steps) stay out of the tick.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

from server.features import FeatureConfig
from server.storage import write_settings


@dataclass(frozen=True, slots=True)
class EngineConfig:
    """Settings of the engine; see the module docstring for the rates."""

    tick_hz: float = 250.0
    step_s: float = 0.001
    publish_hz: float = 60.0
    scene_hz: float = 30.0
    flush_s: float = 0.04
    records_wake: bool = True
    write_mode: str = "live"
    stall_timeout_s: float = 0.5
    max_catchup_s: float = 0.1
    protocols_dir: Path = Path("protocols")
    window_s: float = 0.160
    feature_step_s: float = 0.040
    band_hz: tuple[float, float] | None = (20.0, 500.0)
    switch_interval_s: float | None = 0.0005
    realtime_priority: int | None = None  # SCHED_FIFO priority of the loop thread (opt-in)
    gc_freeze: bool = True  # gc.freeze() at start and per session (see _gc)
    inline_training: bool = False
    # Read the EMG source on a thread of its own every reader_period_s (None: when the
    # clock is the real MonotonicClock; a FakeClock reads inline, deterministically).
    frontend_thread: bool | None = None
    reader_period_s: float = 0.005
    synchronous_publish: bool = False
    # Longest wait for storage to confirm a questionnaire submission [s]; longer (or a
    # failed write) keeps the answers in memory and tells the clinician (_answers).
    answers_timeout_s: float = 5.0

    def __post_init__(self) -> None:
        n = self.steps_per_tick_exact
        if abs(n - round(n)) > 1e-9 or round(n) < 1:
            raise ValueError(
                f"tick_hz: 1/tick_hz ({1 / self.tick_hz:g} s) must be a whole number of"
                f" steps of {self.step_s:g} s"
            )
        for name in (
            "publish_hz", "scene_hz", "flush_s", "stall_timeout_s", "max_catchup_s",
            "answers_timeout_s",
        ):  # fmt: skip
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0")
        write_settings(self.write_mode)  # ValueError naming the known modes

    @property
    def steps_per_tick_exact(self) -> float:
        return 1.0 / (self.tick_hz * self.step_s)

    @property
    def steps_per_tick(self) -> int:
        return round(self.steps_per_tick_exact)

    @property
    def max_catchup_ticks(self) -> int:
        return max(1, round(self.max_catchup_s * self.tick_hz))

    def feature_config(self, fs_hz: float) -> FeatureConfig:
        return FeatureConfig(
            fs_hz=fs_hz, window_s=self.window_s, step_s=self.feature_step_s, band_hz=self.band_hz
        )

    def describe(self) -> dict[str, Any]:
        d = asdict(self)
        d["protocols_dir"] = str(self.protocols_dir)
        d["steps_per_tick"] = self.steps_per_tick
        return d

    @classmethod
    def from_settings(cls, settings: object) -> EngineConfig:
        """An EngineConfig from itself, None, a dict, or any object with same-named
        attributes (e.g. the app's pydantic settings; unknown attributes are ignored)."""
        if isinstance(settings, cls):
            return settings
        if settings is None:
            return cls()
        values: dict[str, Any] = {}
        for f in fields(cls):
            v = (
                settings.get(f.name)
                if isinstance(settings, dict)
                else getattr(settings, f.name, None)
            )
            if v is not None:
                values[f.name] = Path(v) if f.name == "protocols_dir" else v
        return replace(cls(), **values)
