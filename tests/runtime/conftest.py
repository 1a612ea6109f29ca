"""Fixtures: an engine on a FakeClock with the test doubles, synchronous publishing
and inline training, on the project's protocols (protocols/demo.toml)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from server.runtime import Engine, FakeClock, Role, parse_command
from server.runtime._config import EngineConfig
from server.runtime._sources import make_source
from tests.runtime._doubles import FakeTrainer, Hand, Recorder, SimpleController, SineSource

PROTOCOLS = Path(__file__).resolve().parents[2] / "protocols"


class Rig:
    """An engine with its doubles; ``cmd`` sends a clinician command and checks it."""

    def __init__(self, tmp_path: Path, *, reporter: Any = None, **config: Any) -> None:
        self.rec = Recorder()
        self.clock = FakeClock(t0_s=100.0)
        self.trainer = FakeTrainer()
        self.controllers: list[SimpleController] = []
        self.sources: list[SineSource] = []
        cfg = EngineConfig(
            protocols_dir=PROTOCOLS, synchronous_publish=True, inline_training=True, **config
        )
        self.engine = Engine(
            cfg,
            tmp_path / "data",
            self.rec,
            self.clock,
            controller_factory=self._controller,
            trainer=self.trainer,
            dataset_builder=lambda s: {"session_id": s.session_id},
            source_factory=self._source,
            reporter=reporter,
        )
        self.hand = Hand(self.engine, self.rec)

    def _controller(self, model: dict) -> SimpleController:
        c = SimpleController()
        self.controllers.append(c)
        return c

    def _source(self, kind: str, settings: dict, clock_fn: Any, data_dir: Path) -> Any:
        if kind == "virtual":
            src = SineSource(clock_fn)
            self.sources.append(src)
            return src
        return make_source(kind, settings, clock_fn, data_dir)

    def cmd(self, ok: bool = True, role: Role = Role.CLINICIAN, **data: Any) -> Any:
        res = self.engine.handle(parse_command(data), role)
        assert res.ok is ok, res.message
        return res

    def run(self, seconds: float) -> None:
        """Run ``seconds`` of fake time with the scripted hand, then let the writer
        catch up (fake time runs far faster than real time; the real loop never waits)."""
        self.hand.run(self.engine, seconds)
        if self.engine.runner is not None:
            self.engine.runner.session.writer.flush()

    @property
    def runner(self) -> Any:
        return self.engine.runner

    @property
    def phase(self) -> str:
        return self.engine.runner.phase

    def run_until(self, predicate: Any, max_s: float, step_s: float = 0.5) -> float:
        """Run until ``predicate()`` holds; returns the fake seconds it took."""
        waited = 0.0
        while not predicate():
            assert waited < max_s, f"not reached after {max_s} s (phase {self.phase})"
            self.run(step_s)
            waited += step_s
        return waited

    def setup_until_blocks(self) -> None:
        """Create a demo session and go through signal check .. training."""
        self.cmd(type="create_session", participant_code="P01", protocol="demo.toml")
        self.cmd(type="select_source", kind="virtual", settings={})
        self.cmd(type="next_step")  # signal check
        self.run_until(lambda: self.phase == "ready", 5)
        self.cmd(type="next_step")  # calibration
        self.run_until(lambda: self.phase == "ready", 10)
        self.cmd(type="next_step")  # acquisition
        self.run_until(lambda: self.phase == "ready", 40)
        self.cmd(type="next_step")  # train M
        self.run(0.1)
        self.cmd(type="next_step")  # train B
        self.run(0.1)
        assert self.phase == "ready"

    def quick_blocks(self) -> None:
        """A demo session ready for blocks in less fake time: a real calibration, then
        the models the FakeTrainer would return, put in place without acquisition."""
        self.cmd(type="create_session", participant_code="P01", protocol="demo.toml")
        self.cmd(type="select_source", kind="virtual", settings={})
        self.cmd(type="start_calibration")
        self.run_until(lambda: self.phase == "ready", 10)
        s = self.runner.session
        for method in ("M", "B"):
            s.models[method] = self.trainer.train(method, None, lambda info: None)
            s.tau_f_max_nm[method] = 20.0


@pytest.fixture
def rig(tmp_path: Path) -> Any:
    r = Rig(tmp_path)
    yield r
    r.engine.stop()
