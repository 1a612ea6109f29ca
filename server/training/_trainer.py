"""The runtime's ``Trainer`` port (server.runtime.ports): train M or B on a session.

``SessionTrainer(bounds=...).train(method, dataset, progress_cb)`` accepts a
``TrainingDataset`` or a dataset path and returns the model document. Progress goes
to ``progress_cb`` as a dict (``Progress.as_dict()``: evaluations, max_evaluations,
best_cost, elapsed_s, eta_s); a callback that raises cancels the training.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from server.protocol import MtuBounds, load_bounds

from ._dataset import TrainingDataset, load_dataset
from ._evaluate import trivial_rmse
from ._progress import Progress
from ._train_b import BSettings, train_b
from ._train_m import MSettings, train_m

DEFAULT_BOUNDS = Path(__file__).resolve().parents[2] / "protocols" / "mtu_bounds.toml"


class SessionTrainer:
    """Trains with fixed settings; the bounds are read once, when constructed."""

    def __init__(
        self,
        bounds: MtuBounds | str | Path = DEFAULT_BOUNDS,
        m_settings: MSettings | None = None,
        b_settings: BSettings | None = None,
        *,
        train_fraction: float = 0.6,
        split_seed: int = 0,
    ) -> None:
        self.bounds = bounds if isinstance(bounds, MtuBounds) else load_bounds(bounds)
        self.m_settings = m_settings or MSettings()
        self.b_settings = b_settings or BSettings()
        self.train_fraction = train_fraction
        self.split_seed = split_seed

    def dataset(self, dataset: TrainingDataset | str | Path) -> TrainingDataset:
        if isinstance(dataset, TrainingDataset):
            return dataset
        return load_dataset(dataset, train_fraction=self.train_fraction, split_seed=self.split_seed)

    def train(
        self, method: str, dataset: Any, progress_cb: Callable[[dict[str, Any]], object]
    ) -> dict[str, Any]:
        ds = self.dataset(dataset)
        if method == "M":
            doc = train_m(
                ds,
                self.bounds,
                self.m_settings,
                progress=lambda p: progress_cb(p.as_dict()),
            )
        elif method == "B":
            progress_cb(Progress("B", 0, 1, float("nan"), 0.0, 0.0).as_dict())
            doc = train_b(ds, self.b_settings)
            progress_cb(Progress("B", 1, 1, float("nan"), doc["wall_time_s"], 0.0).as_dict())
        else:
            raise ValueError(f"method: expected 'M' or 'B', got {method!r}")
        # The reference a clinician judges the model against: the training-mean angle.
        evaluation = doc.setdefault("evaluation", {})
        if isinstance(evaluation, dict):
            evaluation.setdefault("trivial", trivial_rmse(ds))
        return doc
