"""Fitting method M: simulated annealing of the 2 x 18 MTU parameters (DESIGN §3.8).

Cost: RMSE between the framework's q_f (``signal="q_f"``, the paper) or q_r (the
ablation) and the measured angle over the training trials, plus the constraint
penalties of ``_cost``; optimiser: ``_anneal``. The result is a JSON document whose
``config`` is the trained ``MConfig`` (see ``server.modelfile``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from server.intent import MConfig, build_m_model
from server.modelfile import FORMAT_VERSION, channel_map, versions
from server.mtu import equations as eq
from server.protocol import LIVE_STEP_MS, MtuBounds, MtuStart, check_training_step_ms

from ._anneal import TUNED, AnnealSettings
from ._chains import anneal_chains, chain_budgets
from ._cost import REJECT_COST_RAD, MObjective, Penalties, Signal
from ._dataset import TrainingDataset, TrialRows
from ._progress import ProgressFn
from ._space import parameter_space
from ._start import start_coordinates
from ._step import step_ratio, step_record, training_config


class PenaltySettings(BaseModel):
    """Weights [rad per unit violation] of the constraint penalties (see ``_cost``)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    w_k: Annotated[float, Field(ge=0)] = 1.0
    w_d: Annotated[float, Field(ge=0)] = 1.0
    w_tendon: Annotated[float, Field(ge=0)] = 1.0
    w_width: Annotated[float, Field(ge=0)] = 1.0


class MSettings(BaseModel):
    """Everything a training of M uses besides the dataset and the bounds.

    ``start``: the MTU parameters the annealing starts from (``_start``); None: the
    model's defaults, or a random point with ``anneal.start = "random"``.
    ``step_ms``: the integration step of the cost evaluations [ms] (``_step``; 1: the
    model's own step, the paper's); the trained model runs at ``base.dt_s``.
    ``newton_tol_m``: where the annealing's cost stops the MTUs' Newton [m] (default
    ``BE_TOL_M``: the framework's own step, every training bit for bit as before;
    ``server.mtu._implicit.BE_TOL_TRAIN_M`` costs ~12 % less CPU at the 8 ms step but
    raised the validation RMSE by 0.8 % on average over 10 seeds, benchmarks/RESULTS.md,
    so it is opt-in); stored evaluations always use BE_TOL_M.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    signal: Signal = "q_f"
    anneal: AnnealSettings = TUNED
    penalties: PenaltySettings = PenaltySettings()
    threads: Annotated[int, Field(ge=1, le=64)] = 2
    restarts: Annotated[int, Field(ge=1, le=64)] = 1
    base: MConfig = MConfig()
    start: MtuStart | None = None
    step_ms: float = LIVE_STEP_MS
    newton_tol_m: Annotated[float, Field(ge=eq.BE_TOL_M, le=1e-5)] = eq.BE_TOL_M

    @field_validator("step_ms")
    @classmethod
    def _step(cls, v: float) -> float:
        return check_training_step_ms(v)

    @model_validator(mode="after")
    def _one_start(self) -> MSettings:
        if self.start is not None and self.anneal.start == "random":
            raise ValueError("start: a start point and anneal.start = 'random' exclude each other")
        return self


def m_rows(dataset: TrainingDataset, which: str) -> TrialRows:
    """The rows of ``which`` trials restricted to the MTU channels (the dataset's
    protocol map: extensor, then flexor)."""
    r = dataset.rows(which)  # type: ignore[arg-type]
    ch = list(dataset.mtu_columns)
    return TrialRows(r.e[:, ch].copy(), r.q_rad, r.trial_start, r.positions)


def _constraints_report(parts: Any, obj: MObjective) -> dict[str, Any]:
    raw = parts.raw
    return {
        "k_positive": {
            "enforcement": "penalty w_k x fraction of steps with K <= k_min (kernel clamps K)",
            "violation_fraction": parts.k_violation_fraction,
            "violation_steps": raw[3],
        },
        "d_nonnegative": {
            "enforcement": "penalty w_d x fraction of steps with D < 0 (kernel clamps D)",
            "violation_fraction": parts.d_violation_fraction,
            "violation_steps": raw[4],
        },
        "tendon_stretch": {
            "enforcement": "penalty w_tendon x relative excess over max_tendon_stretch_rel",
            "limit_rel": obj.constraints.max_tendon_stretch_rel,
            "max_strain": parts.max_tendon_strain,
        },
        "width_sum_below_l_ce_init": {
            "enforcement": "penalty w_width x relative excess"
            if obj.apply_width
            else "not applied: infeasible within the bounds (reported only)",
            "applied": obj.apply_width,
            "best_excess_in_box": obj.best_width_excess,
            "excess": list(parts.width_excess),
        },
        "l_ce_bounds": {"enforcement": "kernel clamp, dl_CE/dt = 0 at the bounds"},
        "rejection": {
            "enforcement": f"cost = {REJECT_COST_RAD} rad on a non-finite state or no rest "
            "equilibrium",
            "rejected": parts.rejected,
        },
        "discriminant_fallbacks": raw[5],
        "newton_failures": raw[6],
    }


def train_m(
    dataset: TrainingDataset,
    bounds: MtuBounds,
    settings: MSettings | None = None,
    *,
    progress: ProgressFn | None = None,
    clock: Callable[[], float] = time.perf_counter,
) -> dict[str, Any]:
    """Train M on ``dataset``'s training trials; returns the model document."""
    s = settings or MSettings()
    t0 = clock()
    space = parameter_space(bounds, s.base)
    model = build_m_model(s.base)  # the model's own step (1 ms): what is stored and run
    coarse = step_ratio(s.base, s.step_ms) > 1
    # The cost's model: the same framework at the training step (only dt, the
    # activation filter's per-sample gammas and the delay differ; _step).
    train_model = build_m_model(training_config(s.base, s.step_ms)) if coarse else model
    x0 = space.from_p(model.p)  # the reference point of the width constraint's check
    x_start = x0 if s.start is None else start_coordinates(s.start, space, s.base)
    pen = Penalties(**s.penalties.model_dump())
    kw = {"signal": s.signal, "constraints": bounds.constraints, "penalties": pen, "x_ref": x0}
    # Parallel chains use one core each; a single chain splits each evaluation instead.
    threads = 1 if s.restarts > 1 else s.threads
    train_rows, val_rows = m_rows(dataset, "train"), m_rows(dataset, "validation")
    # The annealing's own cost stops Newton at s.newton_tol_m (default BE_TOL_M, exact;
    # BE_TOL_TRAIN_M: ~30 % fewer velocity evaluations at the 8 ms step, ~12 % less CPU
    # per training, not exact); every evaluation stored below uses BE_TOL_M.
    tol = s.newton_tol_m
    with MObjective(train_model, train_rows, space, threads=threads, newton_tol_m=tol, **kw) as obj:  # type: ignore[arg-type]
        out = anneal_chains(
            obj, space.n, s.anneal, s.restarts, x0=x_start, progress=progress, clock=clock
        )
        if out.cancelled:
            from ._errors import TrainingCancelled

            raise TrainingCancelled("training of M cancelled")
    with MObjective(train_model, train_rows, space, threads=s.threads, **kw) as ts:  # type: ignore[arg-type]
        best_step = ts.parts(out.x)
    config = space.config(out.x, s.base)
    # Every figure stored without "at_training_step" is the model's own 1 ms step,
    # the one the live controller runs: the constraints, the force field's reference
    # (training_max_abs_tau_f_nm) and the validation RMSE.
    at_step: dict[str, Any] = {}
    if coarse:
        with MObjective(model, train_rows, space, threads=s.threads, **kw) as t1:  # type: ignore[arg-type]
            best = t1.parts(out.x)
            report = _constraints_report(best, t1)
        with MObjective(train_model, val_rows, space, threads=s.threads, **kw) as vs:  # type: ignore[arg-type]
            at_step = {
                "step_ms": s.step_ms,
                "train": best_step.to_dict(),
                "validation": vs.parts(out.x).to_dict(),
            }
    else:
        best = best_step
        report = _constraints_report(best, ts)
    with MObjective(model, val_rows, space, threads=s.threads, **kw) as v:  # type: ignore[arg-type]
        val = v.parts(out.x)
    doc: dict[str, Any] = {
        "method": "M",
        "format_version": FORMAT_VERSION,
        "config": config.model_dump(mode="json"),
        "channel_map": channel_map(dataset.channels, "M"),
        "normalizer": dataset.normalizer.model_dump(mode="json"),
        "signal": s.signal,
        "seed": s.anneal.seed,
        "bounds": space.describe(),
        "constraints": report,
        "penalties": s.penalties.model_dump(),
        "optimiser": {
            "implementation": "scipy.optimize.dual_annealing",
            "settings": s.anneal.model_dump(),
            "mapping": s.anneal.mapping(space.n),
            "evaluations": out.evaluations,
            "message": out.chains[out.best].message,
            "threads": s.threads,
            "restarts": s.restarts,
            "parallelism": (
                f"{s.restarts} independent chains in parallel threads, "
                f"{chain_budgets(s.anneal.max_evaluations, s.restarts)} evaluations, chain k "
                "seeded with default_rng([seed, k]); the best kept"
                if s.restarts > 1
                else "training trials in 2 fixed groups evaluated in threads (the kernel "
                "releases the GIL), summed in a fixed order"
            ),
            "start": _start_record(s),
            "training_step": step_record(s.base, s.step_ms, s.newton_tol_m),
        },
        "history": {  # the annealer's costs: at the training step
            "best_cost": out.cost,
            "best_chain": out.best,
            "improvements": [list(t) for t in out.chains[out.best].improvements],
            "costs": out.chains[out.best].costs,
            "chains": [
                {"best_cost": c.cost, "evaluations": c.evaluations, "costs": c.costs}
                for c in out.chains
            ]
            if s.restarts > 1
            else [],
        },
        "evaluation": {
            "train": best.to_dict(),
            "validation": val.to_dict(),
            **({"at_training_step": at_step} if at_step else {}),
        },
        "training_max_abs_tau_f_nm": best.max_abs_tau_f_nm,
        "dataset": dataset.describe(),
        "versions": versions(),
    }
    doc["wall_time_s"] = clock() - t0
    return doc


def _start_record(s: MSettings) -> dict[str, Any]:
    if s.start is not None:
        return {"kind": "file", **s.start.model_dump(mode="json")}
    if s.anneal.start == "random":
        return {"kind": "random"}
    return {"kind": "default", "source": "server.intent.default_mtu_params for both MTUs"}
