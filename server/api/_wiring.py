"""The live server's engine with its seams filled from the other packages.

- ``controller_factory``: a stored model document -> the live controller of method M
  or B (``server.modelfile.make_controller``, which reads the model files
  ``server.training`` writes);
- ``trainer``: :class:`ProtocolTrainer`, i.e. ``server.training.SessionTrainer``
  with the settings of the session's own protocol (``[training]``: evaluations,
  temperature, MLP, split), not fixed ones;
- ``dataset_builder``: the session's own folder (the training loader reads the
  recorded acquisition); the writer is flushed first so the last repetition is in.

A package that is not importable leaves its seam empty: the engine then refuses the
command that needs it with a clear reason (e.g. "no trainer is configured").

``default_engine`` builds what ``settings.engine_mode`` asks for: the engine in a
process of its own (``EngineProcess``, the default: the measured configuration,
benchmarks/RESULTS.md), built there by :func:`process_engine` with the same seams and
training in a further process (``ProcessTrainer``), or the ``Engine`` in this process.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from server.runtime.ports import EngineAPI, ProgressCallback, Publisher, Scene

if TYPE_CHECKING:  # the runtime's engine is imported where it is built
    from server.api._settings import Settings
    from server.runtime import Engine, EngineConfig
    from server.storage import DataRoot

_log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class SessionDataset:
    """What the trainer needs of a live session: its folder and its protocol."""

    folder: Path
    protocol: Any


def session_dataset(session: Any) -> SessionDataset:
    """``dataset_builder`` seam: flush the session's writer, hand over its folder."""
    try:
        session.flush_rows()
        session.writer.flush(timeout_s=10.0)
    except Exception as exc:  # training can still use what is committed
        _log.warning("flushing before training failed: %s", exc)
    return SessionDataset(Path(session.store.folder), session.protocol)


class ProtocolTrainer:
    """``Trainer`` port: ``server.training.SessionTrainer`` set up from the protocol."""

    def __init__(self, threads: int = 1) -> None:
        self.threads = int(threads)

    def train(self, method: str, dataset: Any, progress_cb: ProgressCallback) -> dict[str, Any]:
        from server.training import SessionTrainer, load_dataset, training_settings

        if not isinstance(dataset, SessionDataset):
            raise ValueError("dataset: expected the live session's folder and protocol")
        p = dataset.protocol
        ms, bs = training_settings(p, self.threads)
        trainer = SessionTrainer(p.training.m.bounds, ms, bs)
        ds = load_dataset(
            dataset.folder,
            train_fraction=p.training.train_fraction,
            split_seed=p.training.split_seed,
        )
        return trainer.train(method, ds, progress_cb)


def engine_seams() -> dict[str, Any]:
    """Keyword arguments for ``Engine(...)``: the seams that can be filled here."""
    seams: dict[str, Any] = {}
    from server.modelfile import make_controller

    seams["controller_factory"] = make_controller
    try:
        import server.training

        if hasattr(server.training, "training_settings"):
            seams["trainer"] = ProtocolTrainer()
            seams["dataset_builder"] = session_dataset
    except ImportError as exc:
        _log.warning("no trainer (%s): training is refused", exc)
    return seams


def process_engine(
    config: EngineConfig, data_root: Path, publisher: Publisher, scene: Scene | None
) -> Engine:
    """The factory of the engine process (runs there): the Engine with every seam; the
    trainer runs in a process of its own, so training never takes the loop's GIL."""
    from server.runtime import Engine, ProcessTrainer

    seams = engine_seams()
    if "trainer" in seams:
        seams["trainer"] = ProcessTrainer(seams["trainer"])
    return Engine(config, data_root, publisher, scene=scene, **seams)


def cpu_plan(available: Sequence[int] | None = None) -> tuple[list[int], list[int]] | None:
    """(engine CPUs, web server CPUs): the last CPU for the engine, the others for the
    web server; None with fewer than two CPUs (nothing to separate)."""
    if available is None:
        try:
            available = sorted(os.sched_getaffinity(0))
        except (AttributeError, OSError):
            return None
    cpus = sorted(set(available))
    if len(cpus) < 2:
        return None
    return [cpus[-1]], cpus[:-1]


def pin_this_process(cpus: Sequence[int]) -> bool:
    """Pin every thread of this process (and so the threads they start) to ``cpus``;
    False, with a warning, where the OS refuses."""
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
        for tid in tids:
            os.sched_setaffinity(tid, set(cpus))
    except (AttributeError, OSError, ValueError) as exc:
        _log.warning("could not pin the web server to CPUs %s: %s", list(cpus), exc)
        return False
    return True


def default_engine(
    settings: Settings, data_root: DataRoot, hub: Publisher, scene: Scene | None
) -> EngineAPI:
    """The engine of ``serve`` (real clock, the hub as publisher, the 3D scene, all seams),
    in its own process or in this one as ``settings.engine_mode`` says."""
    from server.runtime import Engine, EngineProcess

    if getattr(settings, "engine_mode", "process") == "inline":
        return Engine(settings, data_root, hub, scene=scene, **engine_seams())
    plan = cpu_plan() if getattr(settings, "pin_cpus", False) else None
    return EngineProcess(
        settings,
        data_root,
        hub,
        scene=scene,
        factory="server.api._wiring:process_engine",
        cpus=None if plan is None else plan[0],
    )
