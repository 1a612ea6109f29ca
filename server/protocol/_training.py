"""Protocol section for training method M (simulated annealing) and baseline B (MLP)."""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field, field_validator

from ._base import StrictModel
from ._bounds import MtuBounds
from ._setup import Seed
from ._start import MtuStart

# The training holds each feature row for one feature period: the feature pipeline's
# step (server.features.FeatureConfig.step_s, 40 ms). A training step must divide it.
FEATURE_PERIOD_MS = 40.0
# MConfig.dt_s's own upper bound (10 ms) and the model's live step (1 ms).
MAX_STEP_MS = 10.0
LIVE_STEP_MS = 1.0


class TrainingM(StrictModel):
    """Simulated annealing of the MTU parameters (DESIGN §3.8).

    Paper (MATLAB simulannealbnd): 500 iterations, 5000 function evaluations,
    initial temperature 300, re-annealing interval 50. ``anneal_preset`` picks the
    dual_annealing schedule: "default" (the CLI's default, ``server.training.TUNED``:
    it anneals within the budget) or "paper" (``initial_temperature`` and
    ``reanneal_interval`` mapped as written; on the unit box T0 = 300 samples almost
    uniformly for the whole budget, docs/training.md §4). The two keys are read only
    by "paper"; every model file records the schedule it ran. ``cost_signal`` "q_f" is
    the paper's choice; "q_r" is the ablation of its supplementary material.
    ``bounds`` is a path (relative to the protocol file) in TOML; the loader
    replaces it with the file's content, so a stored protocol is self-contained.
    ``start`` (optional, the same way): the MTU parameters the annealing starts from
    (``MtuStart``); without it, the model's default parameters.
    ``step_ms``: the integration step of the framework during the training's cost
    evaluations [ms] (the paper's and the live loop's is 1 ms, the default here). It
    must be > 0, at most 10 ms, a whole number of 1 ms steps and divide the 40 ms
    feature period; the trained model always runs at 1 ms (docs/training.md §4,
    "Training step").
    """

    anneal_preset: Literal["default", "paper"] = "default"
    max_evaluations: Annotated[int, Field(gt=0)] = 5000
    max_iterations: Annotated[int, Field(gt=0)] = 500
    initial_temperature: Annotated[float, Field(gt=0)] = 300.0
    reanneal_interval: Annotated[int, Field(gt=0)] = 50
    seed: Seed = 0
    cost_signal: Literal["q_f", "q_r"] = "q_f"
    bounds: MtuBounds
    start: MtuStart | None = None
    step_ms: float = LIVE_STEP_MS

    @field_validator("step_ms")
    @classmethod
    def _step_divides_the_feature_period(cls, v: float) -> float:
        return check_training_step_ms(v)


def check_training_step_ms(step_ms: float) -> float:
    """``step_ms`` if it is a valid training step [ms], else ValueError saying why."""
    v = float(step_ms)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"must be a time > 0 in ms (got {step_ms!r})")
    if v > MAX_STEP_MS:
        raise ValueError(f"must be at most {MAX_STEP_MS:g} ms (the model's dt bound; got {v:g})")
    k = v / LIVE_STEP_MS
    if abs(k - round(k)) > 1e-9:
        raise ValueError(
            f"must be a whole number of the model's {LIVE_STEP_MS:g} ms steps (got {v:g})"
        )
    n = FEATURE_PERIOD_MS / v
    if abs(n - round(n)) > 1e-9:
        raise ValueError(
            f"must divide the {FEATURE_PERIOD_MS:g} ms feature period (got {v:g} ms: "
            f"{n:.3g} steps per feature row); e.g. 1, 2, 4, 5, 8 or 10"
        )
    return v


class TrainingB(StrictModel):
    """MLP regression of q_r from the normalised RMS features (DESIGN §3.7).

    The paper gives no architecture; these defaults are a small network that
    trains in seconds. Names follow sklearn.neural_network.MLPRegressor.
    ``history_windows`` past feature windows are stacked onto the current one.
    """

    hidden_layer_sizes: Annotated[tuple[Annotated[int, Field(gt=0)], ...], Field(min_length=1)] = (
        64,
        64,
    )
    activation: Literal["relu", "tanh", "logistic", "identity"] = "relu"
    solver: Literal["adam", "lbfgs", "sgd"] = "adam"
    alpha: Annotated[float, Field(ge=0)] = 1e-4
    learning_rate_init: Annotated[float, Field(gt=0)] = 1e-3
    max_iter: Annotated[int, Field(gt=0)] = 1000
    early_stopping: bool = True
    history_windows: Annotated[int, Field(ge=0, le=20)] = 0
    seed: Seed = 0


class Training(StrictModel):
    """Split of the acquisition repetitions (by repetition) and the per-method settings."""

    train_fraction: Annotated[float, Field(gt=0, lt=1)] = 0.6
    split_seed: Seed = 0
    m: TrainingM
    b: TrainingB = TrainingB()
