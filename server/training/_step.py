"""The training step of method M: the framework a coarser training step simulates.

The trained model runs at its own ``dt_s`` (1 ms: the live controller, the offline
evaluation). The training's cost evaluations may integrate the same framework with a
step of ``step_ms`` = k model steps (k a whole number, ``step_ms`` dividing the 40 ms
feature period), which costs about 1/k of the CPU (docs/training.md §4, "Training
step"). What changes with the step, and how:

- ``dt_s`` (``MModel.options()[OPT_DT]``, the plant, the MTU's backward Euler, the
  soft limits): ``step_ms`` / 1000;
- ``steps_per_row``: 40 ms / ``step_ms`` steps per feature row, so the cost still
  compares q at the end of each row's hold;
- the Buchanan activation filter, whose gammas are per sample: each real pole
  -gamma at the model's step becomes (-gamma)^k at the coarse one (the same time
  constant, tau = -dt / ln(-gamma)), ``gamma_dt_s`` follows; the first-order kind
  derives its coefficients from its time constants and needs nothing;
- the electromechanical delay: ``delay_steps`` / k coarse steps (must be whole).

Nothing else of ``MConfig`` depends on the step. The MTU parameters being trained do
not, so a parameter vector found at the coarse step is stored and run at 1 ms.
"""

from __future__ import annotations

from typing import Any

from server.intent import MConfig
from server.mtu import equations as eq
from server.protocol import FEATURE_PERIOD_MS, check_training_step_ms

from ._errors import TrainingSettingsError


def steps_per_row(step_ms: float) -> int:
    """Steps of ``step_ms`` per 40 ms feature row (``step_ms`` validated)."""
    return round(FEATURE_PERIOD_MS / _checked(step_ms))


def step_ratio(base: MConfig, step_ms: float) -> int:
    """k: how many of the model's steps (``base.dt_s``) one training step spans."""
    k = _checked(step_ms) * 1e-3 / base.dt_s
    if abs(k - round(k)) > 1e-9 or round(k) < 1:
        raise TrainingSettingsError(
            f"step_ms = {step_ms:g}: not a whole number of the model's {base.dt_s * 1e3:g} ms steps"
        )
    return round(k)


def training_config(base: MConfig, step_ms: float) -> MConfig:
    """``base`` integrated at ``step_ms`` (module docstring); ``base`` itself at k = 1."""
    k = step_ratio(base, step_ms)
    if k == 1:
        return base
    act = base.activation
    if act.delay_steps % k:
        raise TrainingSettingsError(
            f"step_ms = {step_ms:g}: the activation delay of {act.delay_steps} model steps is "
            f"not a whole number of {k}-step training steps"
        )
    dt_s = float(step_ms) / 1000.0
    upd: dict[str, Any] = {"delay_steps": act.delay_steps // k}
    if act.kind == "buchanan":
        # A real pole p = -gamma sampled k times more coarsely is p^k (k whole, so a
        # negative pole stays real); the gammas' own bound |gamma| < 1 holds.
        upd.update(gamma1=-((-act.gamma1) ** k), gamma2=-((-act.gamma2) ** k), gamma_dt_s=dt_s)
    activation = type(act).model_validate({**act.model_dump(), **upd})
    return base.model_copy(update={"dt_s": dt_s, "activation": activation})


def step_record(base: MConfig, step_ms: float, newton_tol_m: float = eq.BE_TOL_M) -> dict[str, Any]:
    """What the model file records about the training step and the annealing's Newton
    tolerance [m] (JSON-ready)."""
    cfg = training_config(base, step_ms)
    a = cfg.activation
    return {
        "step_ms": float(step_ms),
        "steps_per_row": steps_per_row(step_ms),
        "model_dt_s": base.dt_s,
        "training_dt_s": cfg.dt_s,
        "activation": {
            "kind": a.kind,
            "gamma1": a.gamma1,
            "gamma2": a.gamma2,
            "gamma_dt_s": a.gamma_dt_s,
            "delay_steps": a.delay_steps,
        },
        "newton_tol_m": float(newton_tol_m),
        "stored_newton_tol_m": eq.BE_TOL_M,
        "note": "the annealing's cost was evaluated at training_dt_s with the MTUs' Newton "
        "stopping at updates below newton_tol_m (every stored evaluation: "
        "stored_newton_tol_m); the stored config (and every evaluation in this file unless "
        "marked at_training_step) runs at model_dt_s",
    }


def _checked(step_ms: float) -> float:
    try:
        return check_training_step_ms(step_ms)
    except ValueError as exc:
        raise TrainingSettingsError(f"step_ms: {exc}") from None
