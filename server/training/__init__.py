"""Training of method M (simulated annealing of the MTU parameters) and of the
baseline B (MLP + PD), and their offline evaluation (DESIGN §3.7-§3.8).

- datasets: :func:`load_dataset` (session folder or csv/parquet export) ->
  :class:`TrainingDataset` (features, reference angle, trials, split, normaliser, hash);
- M: :func:`train_m` with :class:`MSettings` (:class:`AnnealSettings`: dual_annealing,
  the paper's settings mapped), :class:`ParameterSpace` (Table-1 bounds, unit box),
  :class:`MObjective` (compiled cost + constraint penalties), :func:`training_config`
  (the framework at a coarser training step ``step_ms``);
- B: :func:`train_b` with :class:`BSettings` (sklearn MLP exported to JSON);
- evaluation: :func:`predict_m`, :func:`predict_b`, :func:`summarize`,
  :func:`trivial_rmse`;
- model files: :func:`write_model`, :func:`read_model`, :func:`load_m`, :func:`load_b`
  (re-exported from ``server.modelfile``, where the format lives);
- :class:`SessionTrainer`: the runtime's ``Trainer`` port; :func:`training_settings`:
  M and B settings from a protocol's ``[training]`` section.

See docs/training.md.
"""

from server.modelfile import (
    ModelFileError,
    dumps,
    load_b,
    load_m,
    read_model,
    versions,
    write_model,
)

from ._anneal import AnnealOutcome, AnnealSettings, anneal, preset
from ._chains import ChainsOutcome, anneal_chains
from ._cost import REJECT_COST_RAD, CostParts, MObjective, Penalties, best_width_excess
from ._dataset import TrainingDataset, TrialRows, dataset_hash, load_dataset
from ._errors import DatasetError, TrainingCancelled, TrainingSettingsError
from ._evaluate import (
    TrialPrediction,
    controller_response,
    impedance_b,
    impedance_m,
    predict_b,
    predict_m,
    summarize,
    trivial_rmse,
)
from ._progress import Progress, ProgressFn, TextProgressBar
from ._protocol_settings import training_settings
from ._space import F_ECCENTRIC_MIN, ParameterSpace, parameter_space
from ._split import Split, split_trials
from ._start import read_start, start_coordinates, start_from_model, start_option, start_toml
from ._step import step_ratio, step_record, steps_per_row, training_config
from ._train_b import BSettings, export_mlp, fit_mlp, lagged, train_b
from ._train_m import MSettings, PenaltySettings, m_rows, train_m
from ._trainer import SessionTrainer
from ._trials import TrialSpan, pair_trials

__all__ = [
    "F_ECCENTRIC_MIN",
    "REJECT_COST_RAD",
    "AnnealOutcome",
    "AnnealSettings",
    "BSettings",
    "ChainsOutcome",
    "CostParts",
    "DatasetError",
    "MObjective",
    "MSettings",
    "ModelFileError",
    "ParameterSpace",
    "Penalties",
    "PenaltySettings",
    "Progress",
    "ProgressFn",
    "SessionTrainer",
    "Split",
    "TextProgressBar",
    "TrainingCancelled",
    "TrainingDataset",
    "TrainingSettingsError",
    "TrialPrediction",
    "TrialRows",
    "TrialSpan",
    "anneal",
    "anneal_chains",
    "best_width_excess",
    "controller_response",
    "dataset_hash",
    "dumps",
    "export_mlp",
    "fit_mlp",
    "impedance_b",
    "impedance_m",
    "lagged",
    "load_b",
    "load_dataset",
    "load_m",
    "m_rows",
    "pair_trials",
    "parameter_space",
    "predict_b",
    "predict_m",
    "preset",
    "read_model",
    "read_start",
    "split_trials",
    "start_coordinates",
    "start_from_model",
    "start_option",
    "start_toml",
    "step_ratio",
    "step_record",
    "steps_per_row",
    "summarize",
    "train_b",
    "train_m",
    "training_config",
    "training_settings",
    "trivial_rmse",
    "versions",
    "write_model",
]
