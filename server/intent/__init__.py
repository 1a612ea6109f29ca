"""Motor intent: method M (two MTUs + model + impedance controller) and method B
(MLP + PD) behind one ``IntentController`` interface.

Readable, pure core: ``m_step(state, tau_ext, model) -> (state, signals)``;
``simulate(model, e_rows, ...) -> Trajectory`` (panels A-I). The compiled twin is
``server.kernels.simulate_batch``.
"""

from ._b import BController, BModel, BState, b_initial_state, b_on_features, b_step
from ._inputs import SimulationInputError, check_inputs
from ._io import InputFileError, load_inputs_csv, load_m_config
from ._m_model import EXT, FLEX, GeometryConfig, MConfig, MModel, build_m_model, default_mtu_params
from ._m_step import MSignals, MState, MtuPairState, m_initial_state, m_step, with_input
from ._mlp import MlpModelError, MlpWeights, stack_lags
from ._signals import IntentController, StepSignals, step_signals
from ._simulate import simulate
from ._trajectory import Trajectory

__all__ = [
    "EXT",
    "FLEX",
    "BController",
    "BModel",
    "BState",
    "GeometryConfig",
    "InputFileError",
    "IntentController",
    "MConfig",
    "MModel",
    "MSignals",
    "MState",
    "MlpModelError",
    "MlpWeights",
    "MtuPairState",
    "SimulationInputError",
    "StepSignals",
    "Trajectory",
    "b_initial_state",
    "b_on_features",
    "b_step",
    "build_m_model",
    "check_inputs",
    "default_mtu_params",
    "load_inputs_csv",
    "load_m_config",
    "m_initial_state",
    "m_step",
    "simulate",
    "stack_lags",
    "step_signals",
    "with_input",
]
