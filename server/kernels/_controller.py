"""Method M for the live loop: the compiled step on a preallocated state vector, one
step at a time (``step``) or a stretch of quiet steps at once (``run_stretch``)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from server.intent import MModel, StepSignals, step_signals
from server.mtu import equations as eq

from ._layout import (
    O_A,
    O_D,
    O_K,
    O_TAU_EXT,
    O_TAU_F,
    O_TAU_R,
    ST_DQ_F,
    ST_DQ_R,
    ST_E,
    ST_Q_F,
    ST_Q_R,
)
from ._m_kernel import init_state, step_m
from ._m_stretch import N_WORK, constant_views, pack_constants, run_m_stretch, work_views


class MController:
    """``IntentController`` of method M (about 1-2 µs a step, compiled).

    ``extensor``, ``flexor``: 0-based columns of the extensor's and the flexor's
    channel in the feature row (the protocol's ``[channels]`` minus one, as the model
    file records them; no default, so the map has one source). Inputs are clipped to
    [a_min, 1] (online values may exceed the training maximum).
    """

    method = "M"

    def __init__(self, model: MModel, *, extensor: int, flexor: int, q0_rad: float = 0.0):
        if extensor == flexor or min(extensor, flexor) < 0:
            raise ValueError(f"channels: extensor {extensor}, flexor {flexor} (0-based)")
        self.model = model
        self.dt_s = model.dt_s
        self.channels = (extensor, flexor)  # the MTUs' order: extensor, flexor
        self._a_min = model.config.activation.a_min
        # The MTUs' derived constants (``eq.derive``'s tuples, indices C_*) as two arrays:
        # the kernel reads them by index either way, the same numbers, but a call's
        # argument check costs about 2 µs per 25-tuple and ~0.2 µs per array. With the
        # model's arrays they are views of one vector (a copy: writeable, so the calls'
        # fast argument check takes them; the kernels only read them), which the
        # stretch takes as one argument.
        self._consts = pack_constants(
            np.array(eq.derive(model.p[0]), dtype=np.float64),
            np.array(eq.derive(model.p[1]), dtype=np.float64),
            model.p, model.geom, model.act, model.joint.vector, model.lim, model.options(),
        )  # fmt: skip
        self._c0, self._c1, *args = constant_views(self._consts)
        p, geom, act, joint, lim, opts = args
        self._args = (p, geom, act, joint, lim, opts)
        # The state, the last step's signals (layout O_*), the last stretch step's
        # signals (S_*: StepSignals') and the delay line: views of one array (one
        # argument of the stretch).
        self._work = np.zeros(N_WORK + 2 * model.delay_steps)
        self.state, self.last, self._sig, self._delay = work_views(self._work, model.delay_steps)
        self.reset(q0_rad)

    def reset(self, q0_rad: float = 0.0, *, e_rest: tuple[float, float] | None = None) -> None:
        """Rest state at ``q0_rad`` under the held inputs ``e_rest`` (extensor, flexor;
        normalised, default a_min: a relaxed start). The training starts each trial at
        rest under its first feature row, which ``e_rest`` reproduces."""
        lo = self._a_min
        e0, e1 = (lo, lo) if e_rest is None else (min(max(float(v), lo), 1.0) for v in e_rest)
        p, geom, act = self._args[:3]
        if not init_state(self.state, float(q0_rad), e0, e1, p, geom, act, self._delay):
            raise ValueError(f"q0_rad = {q0_rad}: no isometric equilibrium of the MTUs")

    def on_features(self, row_norm: NDArray[np.float64]) -> None:
        # tolist: the row's values as floats (what float(row[ch]) gives), in one call
        row = np.asarray(row_norm, dtype=np.float64).tolist()
        st, lo = self.state, self._a_min
        ext, flex = self.channels
        v = row[ext]
        if math.isfinite(v):  # else keep holding the last value (quality: the pipeline's)
            st[ST_E] = min(max(v, lo), 1.0)
        v = row[flex]
        if math.isfinite(v):
            st[ST_E + 1] = min(max(v, lo), 1.0)

    def step(self, tau_ext_nm: float) -> StepSignals:
        p, geom, act, joint, lim, opts = self._args
        step_m(self.state, float(tau_ext_nm), self._c0, self._c1, p, geom, act, joint, lim,
               opts, self._delay, self.last)  # fmt: skip
        return self._signals()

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
        ``server.intent.stretch``: ``watch``, ``cols``, the status). The
        same steps as ``n`` calls of ``step``. Returns (k steps, status, the last
        step's signals or None when none ran)."""
        k, status = run_m_stretch(self._work, self._consts, n, q_f_prev_rad, watch, field,
                                  rows, template, cols, t, t_rows)  # fmt: skip
        if not k:
            return k, status, None
        # One tolist of the signals the stretch wrote in StepSignals' order: the same
        # floats ``_signals`` reads from ``state`` and ``last`` (tests/kernels/
        # test_m_stretch.py), without its two conversions and eleven index lookups.
        v = self._sig.tolist()
        return k, status, step_signals(v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7],
                                       v[8], (v[9], v[10]))  # fmt: skip

    def _signals(self) -> StepSignals:
        """The signals of the last step (what ``step`` returns)."""
        st, out = self.state.tolist(), self.last.tolist()  # the same values, as floats
        return step_signals(  # StepSignals' fields in order (q_r .. d, activations)
            st[ST_Q_R], st[ST_DQ_R], st[ST_Q_F], st[ST_DQ_F],
            out[O_TAU_R], out[O_TAU_F], out[O_TAU_EXT], out[O_K], out[O_D],
            (out[O_A], out[O_A + 1]),
        )  # fmt: skip
