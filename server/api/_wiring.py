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
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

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

    def train(self, method: str, dataset: Any, progress_cb: Any) -> dict:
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


def default_engine(settings: Any, data_root: Any, hub: Any, scene: Any) -> Any:
    """The Engine of ``serve``: real clock, the hub as publisher, the 3D scene, all seams."""
    from server.runtime import Engine

    return Engine(settings, data_root, hub, scene=scene, **engine_seams())
