"""Method B: an MLP regression of q from the normalised features of the protocol's
``channels.baseline`` (all 8 by default, DESIGN §3.7).

scikit-learn ``MLPRegressor`` on standardised inputs (and a standardised target),
early stopping, seeded; optionally ``n_lags`` windows stacked (newest first, within
each trial, the first row repeated before a trial's start, as the live controller
does). The weights are exported to ``server.intent.MlpWeights`` (JSON, no pickle),
and the exported numpy forward pass is checked against sklearn's ``predict``.
"""

from __future__ import annotations

import warnings
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from server.control import PdGains
from server.intent import MlpWeights, stack_lags

from ._dataset import TrainingDataset, TrialRows
from ._errors import TrainingSettingsError

EXPORT_TOLERANCE = 1e-12  # |numpy - sklearn| [rad]: same operations, rounding only


class BSettings(BaseModel):
    """MLP and PD settings (names follow sklearn; defaults as protocols/paper.toml)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    hidden_layer_sizes: tuple[Annotated[int, Field(gt=0)], ...] = (64, 64)
    activation: Literal["relu", "tanh", "logistic", "identity"] = "relu"
    solver: Literal["adam", "lbfgs", "sgd"] = "adam"
    alpha: Annotated[float, Field(ge=0)] = 1e-4
    learning_rate_init: Annotated[float, Field(gt=0)] = 1e-3
    max_iter: Annotated[int, Field(gt=0)] = 1000
    early_stopping: bool = True
    validation_fraction: Annotated[float, Field(gt=0, lt=1)] = 0.1
    n_iter_no_change: Annotated[int, Field(gt=0)] = 20
    n_lags: Annotated[int, Field(ge=1, le=21)] = 1
    seed: int = 0
    gains: PdGains = PdGains()


def lagged(rows: TrialRows, n_lags: int) -> np.ndarray:
    """Inputs (m, n_lags c): ``stack_lags`` applied trial by trial."""
    parts = [
        stack_lags(rows.e[rows.trial_start[i] : rows.trial_start[i + 1]], n_lags)
        for i in range(len(rows.trial_start) - 1)
    ]
    return np.vstack(parts)


def _scale(a: np.ndarray) -> np.ndarray:
    s = np.std(a, axis=0)
    return np.where(s > 1e-12, s, 1.0)


def export_mlp(
    mlp: Any,
    x_mean: np.ndarray,
    x_scale: np.ndarray,
    y_mean: float,
    y_scale: float,
    n_lags: int,
) -> MlpWeights:
    """``MlpWeights`` of a fitted sklearn ``MLPRegressor`` trained on standardised data
    (inputs (x - x_mean) / x_scale, target (y - y_mean) / y_scale)."""
    if getattr(mlp, "out_activation_", "identity") != "identity":
        raise TrainingSettingsError("B: the MLP's output activation must be identity")
    return MlpWeights(
        weights=tuple(np.asarray(w, dtype=np.float64) for w in mlp.coefs_),
        biases=tuple(np.asarray(b, dtype=np.float64) for b in mlp.intercepts_),
        activation=str(mlp.activation),
        x_mean=np.asarray(x_mean, dtype=np.float64),
        x_scale=np.asarray(x_scale, dtype=np.float64),
        y_mean=float(y_mean),
        y_scale=float(y_scale),
        n_lags=int(n_lags),
    )


def fit_mlp(dataset: TrainingDataset, settings: BSettings) -> tuple[MlpWeights, dict[str, Any]]:
    """Fit on the training trials' features of the protocol's ``channels.baseline``;
    returns the exported weights and fit information."""
    from dataclasses import replace

    from sklearn.exceptions import ConvergenceWarning
    from sklearn.neural_network import MLPRegressor

    rows = dataset.rows("train")
    rows = replace(rows, e=np.ascontiguousarray(rows.e[:, list(dataset.baseline_columns)]))
    x = lagged(rows, settings.n_lags)
    y = rows.q_rad
    if x.shape[0] < 10:
        raise TrainingSettingsError(f"B: only {x.shape[0]} training rows; need at least 10")
    x_mean, x_scale = x.mean(axis=0), _scale(x)
    y_mean, y_scale = float(y.mean()), float(_scale(y[:, None])[0])
    mlp = MLPRegressor(
        hidden_layer_sizes=settings.hidden_layer_sizes,
        activation=settings.activation,
        solver=settings.solver,
        alpha=settings.alpha,
        learning_rate_init=settings.learning_rate_init,
        max_iter=settings.max_iter,
        early_stopping=settings.early_stopping,
        validation_fraction=settings.validation_fraction,
        n_iter_no_change=settings.n_iter_no_change,
        random_state=settings.seed,
    )
    xs = (x - x_mean) / x_scale
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ConvergenceWarning)
        mlp.fit(xs, (y - y_mean) / y_scale)
    weights = export_mlp(mlp, x_mean, x_scale, y_mean, y_scale, settings.n_lags)
    weights = MlpWeights.from_dict(weights.to_dict())  # what a loader will see
    dev = float(np.max(np.abs(weights.predict(x) - (mlp.predict(xs) * y_scale + y_mean))))
    if not dev <= EXPORT_TOLERANCE:
        raise RuntimeError(f"B: exported MLP differs from sklearn by {dev:g} rad")
    info = {
        "n_iter": int(mlp.n_iter_),
        "loss": float(mlp.loss_),
        "best_validation_score": (
            None if mlp.best_validation_score_ is None else float(mlp.best_validation_score_)
        )
        if settings.early_stopping
        else None,
        "converged": not any(issubclass(w.category, ConvergenceWarning) for w in caught),
        "n_training_rows": int(x.shape[0]),
        "export_max_abs_deviation_rad": dev,
        "standardisation": "inputs and target: mean / population std over the training rows",
    }
    return weights, info


def train_b(
    dataset: TrainingDataset,
    settings: BSettings | None = None,
    *,
    clock: Any = None,
) -> dict[str, Any]:
    """Train B; returns the model document (see ``server.modelfile``), evaluated with the PD
    controller and the plant on the training and validation trials."""
    import time

    from server.modelfile import FORMAT_VERSION, b_model_from, channel_map, versions

    from ._evaluate import predict_b, summarize

    clock = clock or time.perf_counter
    s = settings or BSettings()
    t0 = clock()
    mlp, info = fit_mlp(dataset, s)
    controller = {
        "dt_s": 1e-3,
        "feature_step_s": dataset.feature_config.effective_step_s,
        "derivative_cutoff_hz": 2.0,
        "q_limit_rad": float(np.radians(80.0)),
        "armature": True,
    }
    model = b_model_from(mlp, s.gains, controller, dataset.baseline_columns)
    preds = predict_b(model, dataset)
    summary = summarize(preds)
    tau = max(p.max_abs_tau_f_nm for p in preds if p.split == "train")
    doc: dict[str, Any] = {
        "method": "B",
        "format_version": FORMAT_VERSION,
        "mlp": mlp.to_dict(),
        "gains": {**s.gains.model_dump(), "d_b_nm_s_rad": model.d_b_nm_s_rad},
        "controller": controller,
        "channel_map": channel_map(dataset.channels, "B"),
        "normalizer": dataset.normalizer.model_dump(mode="json"),
        "seed": s.seed,
        "training": {"settings": s.model_dump(mode="json"), "sklearn": info},
        "evaluation": summary,
        "training_max_abs_tau_f_nm": tau,
        "dataset": dataset.describe(),
        "versions": versions(),
    }
    doc["wall_time_s"] = clock() - t0
    return doc
