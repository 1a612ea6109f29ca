"""The training cost of method M: RMSE of q_f (or q_r) over the training trials,
plus penalties for the paper's constraints, evaluated by the compiled kernel.

How each constraint of the paper (reference/table1.md) is enforced:

- K > 0, D >= 0: the kernel enforces them at every step (K := k_min, D := 0) and
  counts the violations; the cost adds ``w_k`` x (fraction of steps with K violated)
  and ``w_d`` x (fraction with D violated) [rad]: a penalty, so the annealer learns
  to avoid them (a clamped K lets the plant fall under gravity).
- tendon stretch <= 0.1 l_see0: penalty ``w_tendon`` x relative excess of the largest
  strain (``(max - 0.1) / 0.1``).
- W_des + W_asc < l_ce_init (l_CE at rest, q = 0, activation a_min): penalty
  ``w_width`` x relative excess per MTU, applied only when the box can satisfy it
  (see ``best_width_excess``); otherwise it is reported, not applied.
- l_CE bounds: the kernel's clamp (dl_CE/dt = 0 at 0.001 l_opt and 0.95 (l_MTU -
  l_see0)); nothing to add.
- a non-finite state or no isometric equilibrium at a trial's start: rejection, the
  cost is ``REJECT_COST_RAD``.

The trials are split into ``N_GROUPS`` fixed groups (balanced by rows), evaluated in
parallel threads (the kernel releases the GIL) and summed in a fixed order: the
result does not depend on the number of threads.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from server.intent import MModel
from server.kernels import (
    C_D_VIOL,
    C_K_VIOL,
    C_MAX_ABS_TAU_F,
    C_MAX_TENDON_STRAIN,
    C_N,
    C_NO_EQUILIBRIUM,
    C_NONFINITE,
    C_SSE_QF,
    C_SSE_QR,
    N_COST,
    cost_batch,
    rest_l_ce,
    steps_per_feature_row,
)
from server.mtu import equations as eq
from server.protocol import MtuConstraints

from ._dataset import TrialRows
from ._space import ParameterSpace

REJECT_COST_RAD = 10.0
N_GROUPS = 2
_MAX_COLS = (C_MAX_TENDON_STRAIN, C_MAX_ABS_TAU_F, C_NONFINITE)
_I = {n: i for i, n in enumerate(("l_ce_opt", "dW_des", "dW_asc", "l_see0"))}
Signal = Literal["q_f", "q_r"]


@dataclass(frozen=True, slots=True)
class Penalties:
    """Weights of the constraint penalties [rad per unit of violation]."""

    w_k: float = 1.0
    w_d: float = 1.0
    w_tendon: float = 1.0
    w_width: float = 1.0


@dataclass(frozen=True, slots=True)
class CostParts:
    """One evaluation: the cost [rad] and what it is made of."""

    cost: float
    rmse_qf_rad: float
    rmse_qr_rad: float
    k_violation_fraction: float
    d_violation_fraction: float
    max_tendon_strain: float
    width_excess: tuple[float, float]
    max_abs_tau_f_nm: float
    rejected: str | None
    raw: tuple[float, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "cost": self.cost,
            "rmse_q_f_rad": self.rmse_qf_rad,
            "rmse_q_r_rad": self.rmse_qr_rad,
            "k_violation_fraction": self.k_violation_fraction,
            "d_violation_fraction": self.d_violation_fraction,
            "max_tendon_strain": self.max_tendon_strain,
            "width_excess": list(self.width_excess),
            "max_abs_tau_f_nm": self.max_abs_tau_f_nm,
            "rejected": self.rejected,
        }


def _groups(rows: TrialRows, n_groups: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Contiguous (e, q, trial_start) per group; trials dealt to the lightest group."""
    lengths = np.diff(rows.trial_start)
    members: list[list[int]] = [[] for _ in range(n_groups)]
    load = [0] * n_groups
    for t in sorted(range(len(lengths)), key=lambda i: (-lengths[i], i)):
        g = min(range(n_groups), key=lambda k: (load[k], k))
        members[g].append(t)
        load[g] += int(lengths[t])
    out = []
    for mem in members:
        if not mem:
            continue
        mem.sort()
        sl = [slice(rows.trial_start[i], rows.trial_start[i + 1]) for i in mem]
        e = np.ascontiguousarray(np.vstack([rows.e[s] for s in sl]))
        q = np.ascontiguousarray(np.concatenate([rows.q_rad[s] for s in sl]))
        st = np.cumsum([0] + [s.stop - s.start for s in sl]).astype(np.int64)
        out.append((e, q, st))
    return out


def best_width_excess(space: ParameterSpace, model: MModel, x_ref: np.ndarray) -> float:
    """The smallest (W_des + W_asc - l_ce_init) / l_ce_init the box allows near x_ref:
    l_ce_opt, dW_des and dW_asc at their lower bounds, the rest as at x_ref. >= 0 means
    the constraint cannot be met (e.g. Table 1 read in metres with l_see0 = 2/3 l_MTU0:
    W >= 0.05 m x 1.4 = 0.070 m while l_ce_init < l_MTU0 / 3 = 0.070 m)."""
    x = np.array(x_ref, dtype=np.float64)
    for j, lab in enumerate(space.labels):
        if lab.split(".")[1] in ("l_ce_opt", "dW_des", "dW_asc"):
            x[j] = 0.0
    return max(width_excess(space.to_p(x), model))


def width_excess(p: np.ndarray, model: MModel) -> tuple[float, float]:
    """(W_des + W_asc - l_ce_init) / l_ce_init per MTU (<= 0: satisfied); inf if no rest
    equilibrium exists."""
    out = []
    # compiled: the same equilibrium_l_ce as in Python, bit for bit, ~100x cheaper
    rest = rest_l_ce(0.0, float(model.config.activation.a_min), p, model.geom)
    for i in range(2):
        l_ce, ok = float(rest[0, i]), rest[1, i] != 0.0
        w = p[i, 1] * (p[i, 2] + p[i, 3])
        out.append(float((w - l_ce) / l_ce) if ok and l_ce > 0 else math.inf)
    return out[0], out[1]


class MObjective:
    """cost(x) for unit-box coordinates x; ``parts(x)`` for the breakdown.

    ``threads`` > 1 evaluates the groups in a thread pool; call ``close()`` (or use as a
    context manager) to release it. The integration step is ``model.dt_s`` (a coarse
    training step: a model of ``training_config``); ``steps_per_row`` follows from it
    (40 ms per feature row), and a different value given is an error.
    ``newton_tol_m``: the MTUs' Newton tolerance [m] (``cost_batch``); the default is the
    framework's own, the annealing's objective uses ``BE_TOL_TRAIN_M``.
    """

    def __init__(
        self,
        model: MModel,
        rows: TrialRows,
        space: ParameterSpace,
        *,
        signal: Signal = "q_f",
        constraints: MtuConstraints | None = None,
        penalties: Penalties | None = None,
        apply_width: bool | None = None,
        x_ref: np.ndarray | None = None,
        threads: int = 2,
        steps_per_row: int | None = None,
        newton_tol_m: float = eq.BE_TOL_M,
    ) -> None:
        if signal not in ("q_f", "q_r"):
            raise ValueError(f"signal: expected 'q_f' or 'q_r', got {signal!r}")
        if rows.e.ndim != 2 or rows.e.shape[1] != 2:
            raise ValueError(
                f"rows.e: expected the 2 MTU inputs (extensor, flexor) per row, got shape "
                f"{rows.e.shape}; use m_rows() to select channels 4 and 8"
            )
        self.model = model
        self.space = space
        self.signal = signal
        self.constraints = constraints or space.bounds.constraints
        self.penalties = penalties or Penalties()
        x_ref = space.from_p(model.p) if x_ref is None else x_ref
        self.best_width_excess = float(best_width_excess(space, model, x_ref))
        wanted = self.constraints.width_sum_below_l_ce_init
        feasible = bool(self.best_width_excess < 0.0)
        self.apply_width = (wanted and feasible) if apply_width is None else apply_width
        # One place sets the step: the model's dt (its options' OPT_DT, and a training
        # model of ``_step.training_config`` for a coarse step); steps_per_row follows.
        spr = steps_per_feature_row(model)
        if steps_per_row is not None and int(steps_per_row) != spr:
            raise ValueError(
                f"steps_per_row = {steps_per_row} disagrees with the model's dt_s = "
                f"{model.dt_s:g} s ({spr} steps per 40 ms feature row)"
            )
        self.steps_per_row = spr
        self.dt_s = model.dt_s
        self.newton_tol_m = float(newton_tol_m)
        self.groups = _groups(rows, N_GROUPS)
        self.n_rows = int(rows.q_rad.shape[0])
        self._pool = ThreadPoolExecutor(max_workers=threads) if threads > 1 else None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def __enter__(self) -> MObjective:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def raw(self, p: np.ndarray) -> np.ndarray:
        """The kernel's C_* vector over all groups (sums; maxima where a maximum)."""

        def one(g: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
            return cost_batch(
                self.model, g[0], g[1], g[2], self.steps_per_row, p, self.newton_tol_m
            )

        parts = (
            list(self._pool.map(one, self.groups)) if self._pool else [one(g) for g in self.groups]
        )
        res = np.zeros(N_COST)
        for r in parts:
            for c in range(N_COST):
                res[c] = max(res[c], r[c]) if c in _MAX_COLS else res[c] + r[c]
        return res

    def parts(self, x: np.ndarray) -> CostParts:
        p = self.space.to_p(x)
        we = width_excess(p, self.model)
        r = self.raw(p)
        n = r[C_N]
        rejected = None
        if r[C_NO_EQUILIBRIUM] > 0:
            rejected = "no isometric equilibrium at a trial start"
        elif r[C_NONFINITE] > 0 or not np.all(np.isfinite(r)):
            rejected = "non-finite state"
        elif n < self.n_rows:
            rejected = "simulation stopped early"
        rmse_f = math.sqrt(r[C_SSE_QF] / n) if n > 0 else math.inf
        rmse_r = math.sqrt(r[C_SSE_QR] / n) if n > 0 else math.inf
        steps = max(n * self.steps_per_row, 1.0)
        kf, df = r[C_K_VIOL] / steps, r[C_D_VIOL] / steps
        strain = r[C_MAX_TENDON_STRAIN]
        if rejected is not None:
            cost = REJECT_COST_RAD
        else:
            pen = self.penalties
            lim = self.constraints.max_tendon_stretch_rel
            cost = (rmse_f if self.signal == "q_f" else rmse_r) + pen.w_k * kf + pen.w_d * df
            cost += pen.w_tendon * max(0.0, strain - lim) / lim
            if self.apply_width:
                cost += pen.w_width * sum(min(max(0.0, w), 1e3) for w in we)
            cost = min(cost, REJECT_COST_RAD)
        return CostParts(
            float(cost),
            float(rmse_f),
            float(rmse_r),
            float(kf),
            float(df),
            float(strain),
            (float(we[0]), float(we[1])),
            float(r[C_MAX_ABS_TAU_F]),
            rejected,
            tuple(float(v) for v in r),
        )

    def __call__(self, x: np.ndarray) -> float:
        return self.parts(x).cost
