"""Every engine implementation conforms to ``server.runtime.ports.EngineAPI``.

The static half of this test is mypy (``make test`` runs it over this file, strict):
each implementation is assigned to a variable of type ``EngineAPI``, so a method that
is missing, renamed or has an incompatible signature in ``Engine``, ``EngineProcess``
or a test double is a type error. The runtime half checks the same for the methods'
presence (``runtime_checkable``), so a plain pytest run catches a missing one too.
"""

from __future__ import annotations

from pathlib import Path

from server.runtime import Engine, EngineConfig, EngineProcess, FakeClock, NullPublisher
from server.runtime.ports import EngineAPI
from server.storage import DataRoot
from tests.api._support import FakeEngine


def _engine(tmp_path: Path) -> EngineAPI:
    engine: EngineAPI = Engine(EngineConfig(), tmp_path / "a", NullPublisher(), FakeClock())
    return engine


def _process(tmp_path: Path) -> EngineAPI:
    engine: EngineAPI = EngineProcess(EngineConfig(), tmp_path / "b", NullPublisher())
    return engine


def _fake(tmp_path: Path) -> EngineAPI:
    engine: EngineAPI = FakeEngine(DataRoot(tmp_path / "c"))
    return engine


def test_every_engine_implements_the_contract(tmp_path: Path) -> None:
    for build in (_engine, _process, _fake):
        engine = build(tmp_path)
        assert isinstance(engine, EngineAPI), type(engine).__name__


def test_a_class_without_the_api_does_not_conform() -> None:
    class Partial:
        def start(self) -> None: ...

    assert not isinstance(Partial(), EngineAPI)
