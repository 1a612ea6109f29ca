"""The server's engine, headless: a fake clock, a virtual participant, the real trainer.

The demo drives ``server.runtime.Engine`` exactly as the dashboard does, through
commands (``create_session`` / ``open_session``, ``select_source``, ``start_calibration``,
``train``, ``start_block``, ``ready``, ``abort``), and advances it with
``Engine.run_ticks`` on a ``FakeClock``, so a tick takes only its compute time.
Everything a session stores is stored by the engine's own code.

The source is the runtime's own kind "virtual" (``server.participants``' source; the
engine shows it the session's screen). Seams filled here: the controller factory (a
model document of ``server.training`` -> ``MController`` / ``BController``), the
trainer (``server.training.SessionTrainer`` with the demo's settings) and the dataset
builder (the synthesised dataset, loaded once).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from server.modelfile import make_controller
from server.runtime import CommandResult, Engine, FakeClock, Role, parse_command


class DemoRunError(RuntimeError):
    """The engine refused a step of the demo (the message has the engine's reason)."""


def controller_from_model(doc: dict[str, Any]) -> Any:
    """The live controller of a model document: the server's own factory."""
    return make_controller(doc)


class _Events:
    """Publisher: hands the engine's events to ``on_event``, drops everything else."""

    def __init__(self, on_event: Callable[[dict[str, Any]], None]) -> None:
        self.on_event = on_event

    def publish(self, topic: str, payload: dict) -> None:
        if topic == "events":
            self.on_event(payload)


# The configured frame rates (stored with the session's runtime settings); the ticker
# builds frames on demand only, see HeadlessEngine.
HEADLESS_PUBLISH_HZ = 1.0
# Session time between hand-offs to storage [s]: at >= 50x real time 0.5 s of session
# time is < 10 ms of wall time, within the live engine's ~100 ms crash budget.
HEADLESS_FLUSH_S = 0.5
# The writer's SQLite settings (server.storage._write_settings): a rollback journal, no
# fsync, 200 ms commits. A crashed in-silico task is rerun (Dask retries it) and
# continues from what was committed; a file a power cut spoiled is simulated again. So
# it needs no power-cut durability; the live server keeps its (DESIGN §4).
HEADLESS_WRITE_MODE = "insilico"


class HeadlessEngine:
    """An Engine on a FakeClock with the demo's seams; ``cmd`` sends commands."""

    def __init__(
        self,
        data_root: Path,
        protocols_dir: Path,
        *,
        trainer: Any,
        dataset: Any,
        tick_hz: float,
        on_event: Callable[[dict[str, Any]], None],
    ) -> None:
        self.clock = FakeClock()
        config = {
            "tick_hz": tick_hz,
            "protocols_dir": protocols_dir,
            "synchronous_publish": True,  # events reach on_event within the tick
            "inline_training": True,  # a training thread would race the fake clock
            # No page watches a headless engine: its frames (and 3D scene updates) go
            # nowhere, and building one per tick took ~7 % of the in-silico loop.
            "publish_hz": HEADLESS_PUBLISH_HZ,
            "scene_hz": HEADLESS_PUBLISH_HZ,
            "flush_s": HEADLESS_FLUSH_S,
            "records_wake": False,  # records ride the writer's interval commits
            "write_mode": HEADLESS_WRITE_MODE,
        }
        self.engine = Engine(
            config,
            data_root,
            _Events(on_event),
            self.clock,
            controller_factory=controller_from_model,
            trainer=trainer,
            dataset_builder=lambda session: dataset,
            external_dataset=True,
        )
        # Nobody subscribes: state frames only when a snapshot asks (the engine has no
        # scene); at one per simulated second they still took ~1 % of the loop.
        self.engine.ticker.frames_on_demand()
        self.tick_hz = float(tick_hz)

    def cmd(self, role: Role = Role.CLINICIAN, *, ok: bool = True, **data: Any) -> CommandResult:
        res = self.engine.handle(parse_command(data), role)
        if ok and not res.ok:
            raise DemoRunError(f"{data.get('type')}: {res.message}")
        return res

    @property
    def phase(self) -> str:
        runner = self.engine.runner
        return "idle" if runner is None else runner.phase

    def state(self) -> dict[str, Any]:
        """The open session's description (plan, steps done, models, calibrated)."""
        snap = self.engine.snapshot()
        return snap.get("session", {}) if snap.get("open") else {}

    def run_until(self, done: Callable[[], bool], max_s: float, chunk_s: float = 1.0) -> float:
        """Advance until ``done()``; returns the simulated seconds. DemoRunError after
        ``max_s`` of simulated time (a block that cannot end is a bug, not a wait)."""
        ticks = max(1, round(chunk_s * self.tick_hz))
        t = 0.0
        while not done():
            if t > max_s:
                raise DemoRunError(f"not done after {max_s:.0f} s of simulated time ({self.phase})")
            self.engine.run_ticks(ticks)
            t += ticks / self.tick_hz
        return t

    def stop(self) -> None:
        self.engine.stop()
