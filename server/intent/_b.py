"""Method B: MLP regression of q_r from the 8-channel features plus a stiff PD law.

DESIGN §3.7: ``tau_f = K_B (q_r - q_f) + D_B (dq_r - dq_f) + g(q_r)``, K_B = 100
N·m/rad, D_B from the "paper" or "critical" option (recorded with the model). q_r
arrives with each feature window (every 40 ms) and is held; dq_r is a causal
filtered derivative run at that rate (a derivative of the held 1 kHz signal would
be a train of spikes).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields
from itertools import chain
from typing import Any

import numpy as np
from numpy.typing import NDArray

from server.control import FilteredDerivative, PdGains, filtered_derivative_step, pd_torque_nm
from server.dynamics import JointCoefficients, gravity_torque_nm, plant_step_scalar

from ._b_stretch import (
    B_CV,
    B_D,
    B_DT,
    B_K,
    B_SIG,
    N_X,
    X_DQ_F,
    X_DQ_R,
    X_Q_F,
    X_Q_R,
    run_b_stretch,
)
from ._mlp import MlpWeights
from ._mlp_one import MlpOne
from ._signals import StepSignals, step_signals


@dataclass(frozen=True, slots=True)
class BModel:
    """A trained baseline: the MLP, the PD gains and the rates. ``inputs``: the 0-based
    columns of the feature row the MLP reads, in its order (the protocol's
    ``channels.baseline``, recorded with the model); None: every column."""

    mlp: MlpWeights
    gains: PdGains
    joint: JointCoefficients
    dt_s: float = 1e-3
    feature_step_s: float = 0.040
    derivative_cutoff_hz: float = 2.0
    q_limit_rad: float = math.radians(80.0)
    inputs: tuple[int, ...] | None = None

    @property
    def d_b_nm_s_rad(self) -> float:
        return self.gains.d_b_nm_s_rad(self.joint.inertia_kg_m2)


@dataclass(frozen=True, slots=True)
class BState:
    q_r_rad: float
    dq_r_rad_s: float
    q_f_rad: float
    dq_f_rad_s: float
    deriv_z: float
    history: tuple[tuple[float, ...], ...]  # newest feature rows first, n_lags long


_BSTATE_SET = tuple(BState.__dict__[f.name].__set__ for f in fields(BState))


def with_plant(st: BState, q_f_rad: float, dq_f_rad_s: float) -> BState:
    """``BState(st.q_r_rad, st.dq_r_rad_s, q_f_rad, dq_f_rad_s, st.deriv_z, st.history)``
    through the slots' setters (the frozen ``__init__``'s per-field ``object.__setattr__``
    skipped): once per engine tick in ``run_stretch``."""
    new: BState = object.__new__(BState)
    a, b, c, d, e, f = _BSTATE_SET
    a(new, st.q_r_rad)
    b(new, st.dq_r_rad_s)
    c(new, q_f_rad)
    d(new, dq_f_rad_s)
    e(new, st.deriv_z)
    f(new, st.history)
    return new


def b_initial_state(model: BModel, q0_rad: float = 0.0) -> BState:
    deriv = FilteredDerivative(model.feature_step_s, model.derivative_cutoff_hz)
    return BState(q0_rad, 0.0, q0_rad, 0.0, float(deriv.initial_state(q0_rad)[0]), ())


def b_on_features(state: BState, row_norm: NDArray[np.float64], model: BModel) -> BState:
    """A new feature window: predict q_r, update its filtered derivative."""
    x = np.asarray(row_norm, dtype=np.float64).ravel()
    row = tuple((x if model.inputs is None else x[list(model.inputs)]).tolist())
    n_lags = model.mlp.n_lags
    history = (row, *state.history)[:n_lags]
    history = history + (history[-1],) * (n_lags - len(history))
    # The lags newest first, as one vector (what np.concatenate(history) gives).
    z = np.fromiter(chain.from_iterable(history), np.float64, n_lags * len(row))
    q_r = model.mlp.predict_one(z)
    # The regression is unbounded: the intent never leaves the joint's range.
    q_r = min(max(q_r, -model.q_limit_rad), model.q_limit_rad)
    dq_r, deriv_z = _derivative(model.feature_step_s, model.derivative_cutoff_hz).step(
        q_r, state.deriv_z
    )
    # Built field by field, what replace(state, ...) gives (one per window, 25 Hz).
    return BState(q_r, float(dq_r), state.q_f_rad, state.dq_f_rad_s, float(deriv_z), history)


def with_intent(
    st: BState, q_r_rad: float, dq_r_rad_s: float, deriv_z: float, history: tuple[Any, ...]
) -> BState:
    """``BState(q_r_rad, dq_r_rad_s, st.q_f_rad, st.dq_f_rad_s, deriv_z, history)``
    through the slots' setters, as ``with_plant`` (once per feature window)."""
    new: BState = object.__new__(BState)
    a, b, c, d, e, f = _BSTATE_SET
    a(new, q_r_rad)
    b(new, dq_r_rad_s)
    c(new, st.q_f_rad)
    d(new, st.dq_f_rad_s)
    e(new, deriv_z)
    f(new, history)
    return new


class BWindow:
    """``b_on_features`` for one model with its per-window work prepared: the input
    columns as an index array, the MLP on preallocated rows (``MlpOne``, the same BLAS
    calls), the derivative's coefficients. The same state, bit for bit
    (``tests/intent/test_mlp_one.py``)."""

    __slots__ = ("_coef", "_inputs", "_lim", "_mlp", "_n_lags")

    def __init__(self, model: BModel) -> None:
        self._inputs = None if model.inputs is None else np.array(model.inputs, dtype=np.intp)
        self._n_lags = model.mlp.n_lags
        self._mlp = MlpOne(model.mlp)
        self._coef = _derivative(model.feature_step_s, model.derivative_cutoff_hz).coefficients
        self._lim = model.q_limit_rad

    def next(self, state: BState, row_norm: NDArray[np.float64]) -> BState:
        """The state after the feature window ``row_norm`` (c,) [normalised]."""
        x = np.asarray(row_norm, dtype=np.float64).ravel()
        xi = x if self._inputs is None else x[self._inputs]
        row = tuple(xi.tolist())
        n_lags = self._n_lags
        if n_lags == 1:  # the input is the row itself (what the concatenation gives)
            history: tuple[tuple[float, ...], ...] = (row,)
            z = xi
        else:
            history = (row, *state.history)[:n_lags]
            history = history + (history[-1],) * (n_lags - len(history))
            z = np.fromiter(chain.from_iterable(history), np.float64, n_lags * len(row))
        q_r = self._mlp.predict(z)
        lim = self._lim
        q_r = min(max(q_r, -lim), lim)
        b0, b1, a1 = self._coef
        dq_r, deriv_z = filtered_derivative_step(q_r, state.deriv_z, b0, b1, a1)
        return with_intent(state, q_r, float(dq_r), float(deriv_z), history)


@functools.lru_cache(maxsize=8)
def _derivative(step_s: float, cutoff_hz: float) -> FilteredDerivative:
    """The filter of dq_r (its coefficients depend on the rates only: made once)."""
    return FilteredDerivative(step_s, cutoff_hz)


def b_step(state: BState, tau_ext_nm: float, model: BModel) -> tuple[BState, StepSignals]:
    """One fixed step of the PD law and the plant."""
    cv = model.joint.vector
    g_r = gravity_torque_nm(state.q_r_rad, cv)
    k, d = model.gains.k_b_nm_rad, model.d_b_nm_s_rad
    tau_f = pd_torque_nm(
        state.q_r_rad, state.dq_r_rad_s, state.q_f_rad, state.dq_f_rad_s, k, d, g_r
    )
    q_f, dq_f, _ = plant_step_scalar(
        state.q_f_rad, state.dq_f_rad_s, tau_f, tau_ext_nm, model.dt_s, cv
    )
    # Built field by field, what replace(state, q_f_rad=..., dq_f_rad_s=...) gives: the
    # generic replace cost about as much as the step's arithmetic (1 kHz).
    new = BState(
        state.q_r_rad, state.dq_r_rad_s, float(q_f), float(dq_f), state.deriv_z, state.history
    )
    return new, StepSignals(
        q_r_rad=state.q_r_rad,
        dq_r_rad_s=state.dq_r_rad_s,
        q_f_rad=new.q_f_rad,
        dq_f_rad_s=new.dq_f_rad_s,
        tau_r_nm=0.0,
        tau_f_nm=float(tau_f),
        tau_ext_nm=float(tau_ext_nm),
        k_nm_rad=k,
        d_nm_s_rad=d,
    )


class BController:
    """Stateful wrapper for the loop (``IntentController``): one step at a time
    (``step``) or a stretch of quiet steps in compiled code (``run_stretch``)."""

    method = "B"

    def __init__(self, model: BModel, q0_rad: float = 0.0) -> None:
        self.model = model
        self.dt_s = model.dt_s
        self.state = b_initial_state(model, q0_rad)
        # what b_step uses: the gains and the model's step
        self._gains = (model.gains.k_b_nm_rad, model.d_b_nm_s_rad, model.dt_s)
        # The stretch's one array (layout B_*, writeable: a read-only array misses the
        # compiled call's fast argument check): its numeric state x (q_r, dq_r, q_f,
        # dq_f), the last step's signals (S_*: StepSignals'), the gains and step, and a
        # copy of the joint's coefficients (the stretch only reads those).
        cv = model.joint.vector
        self._work = np.zeros(B_CV + cv.shape[0])
        self._work[B_K], self._work[B_D], self._work[B_DT] = self._gains
        self._work[B_CV:] = cv
        self._x = self._work[:N_X]
        self._sig = self._work[B_SIG:B_K]
        self._x_state: BState | None = None  # the state whose numbers ``_x`` holds
        self._window = BWindow(model)  # b_on_features, prepared

    @property
    def state(self) -> BState:
        """The controller's state. After a stretch its plant part (q_f, dq_f) is in
        ``_x`` until read: ``with_plant`` of x's floats, the state ``run_stretch`` made
        each engine tick before (the same floats: the kernel writes q_f and dq_f to x
        and to the signals alike)."""
        if self._plant_in_x:
            x = self._x
            q_f, dq_f = float(x[X_Q_F]), float(x[X_DQ_F])
            self._state = self._x_state = with_plant(self._state, q_f, dq_f)
            self._plant_in_x = False
        return self._state

    @state.setter
    def state(self, st: BState) -> None:
        self._state = st
        self._plant_in_x = False

    def reset(self, q0_rad: float = 0.0) -> None:
        self.state = b_initial_state(self.model, q0_rad)

    def on_features(self, row_norm: NDArray[np.float64]) -> None:
        self.state = self._window.next(self.state, row_norm)

    def step(self, tau_ext_nm: float) -> StepSignals:
        self.state, signals = b_step(self.state, tau_ext_nm, self.model)
        return signals

    def run_stretch(
        self,
        n: int,
        q_f_prev_rad: float,
        watch: NDArray[np.float64],
        field: NDArray[np.float64],
        rows: NDArray[np.float64],
        template: NDArray[np.float64],
        cols: NDArray[np.int64],
        t: NDArray[np.float64],
        t_rows: NDArray[np.float64],
    ) -> tuple[int, int, StepSignals | None]:
        """Up to ``n`` quiet steps in one compiled call, their ``state`` rows written into
        ``rows`` and their times (the steps' ``t``) into ``t_rows`` (see
        ``server.intent.stretch``): the same steps as ``n`` calls of
        ``step``. Returns (k steps, status, the last step's signals or None)."""
        st, x = self._state, self._x
        # else ``x`` holds st's numbers, or is ahead of it by the last stretch's plant
        if not self._plant_in_x and st is not self._x_state:
            x[X_Q_R], x[X_DQ_R], x[X_Q_F], x[X_DQ_F] = (
                st.q_r_rad, st.dq_r_rad_s, st.q_f_rad, st.dq_f_rad_s
            )  # fmt: skip
            self._x_state = st
        k, status = run_b_stretch(self._work, n, q_f_prev_rad, watch, field, rows,
                                  template, cols, t, t_rows)  # fmt: skip
        if not k:
            return k, status, None
        # One tolist of the signals the stretch wrote in StepSignals' order (S_*): q_f,
        # dq_f and the torques as floats. q_r, dq_r and the gains stay the Python
        # objects ``b_step`` passes on (tests/intent/test_b_stretch.py: equal signals).
        v = self._sig.tolist()
        q_f, dq_f = v[2], v[3]
        # x's q_f and dq_f are these (the kernel steps x): the new state is
        # with_plant(st, q_f, dq_f), made when ``state`` is read (once per feature window)
        self._plant_in_x = True
        k_b, d_b, _ = self._gains
        signals = step_signals(  # StepSignals' fields in order (q_r .. d), no activations
            st.q_r_rad, st.dq_r_rad_s, q_f, dq_f, 0.0, v[5], v[6], k_b, d_b,
        )  # fmt: skip
        return k, status, signals
