"""Offline evaluation of trained models on a dataset, trial by trial.

- M: the compiled framework (``simulate_batch``) from rest at each trial's first
  reference angle, no force field; q_f and q_r sampled where the training cost
  compares them (the end of each feature's 40 ms hold).
- B: ``BController`` at 1 ms: the MLP's q_r held per feature window, the PD law and
  the plant.
- the trivial predictor: the training-mean angle.

Smoothness of q_f (the ablation's question: does the controller oscillate?): SPARC
of |dq_f/dt| at 1 kHz per trial (``server.metrics.sparc``; closer to 0 is smoother)
next to the SPARC of the measured movement, the total variation of q_f over that of
the reference (1 = no extra back-and-forth) and the RMS of q_f - q_r.

The controller's own dynamics (``impedance_m``): with tau_ext = 0 and q_f = q_r at the
start, the law's feed-forward (M ddq_r + g(q_r)) makes q_f follow q_r exactly whatever
K and D are, as long as the error dynamics M e'' + D e' + (K + dg/dq) e = 0 are stable.
So the gains show only in the damping ratio zeta = D / (2 sqrt((K + dg/dq) M)), the
share of steps where K + dg/dq <= 0 (unstable), and the response to a perturbation:
a torque pulse on the plant mid-trial, with the peak of |q_f - q_r| after it and the
number of sign changes of q_f - q_r (above 10 % of that peak) in the next 3.5 s.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from server.features import Normalizer
from server.intent import BController, BModel, MModel
from server.kernels import simulate_batch
from server.metrics import sparc

from ._dataset import TrainingDataset

STEP_FS_HZ = 1000.0


@dataclass(frozen=True, slots=True)
class TrialPrediction:
    """One trial: comparison instants ``t_s`` (rows,), reference and predictions [rad]."""

    position: int
    index: int
    axis: str
    split: str
    t_s: np.ndarray
    q_ref_rad: np.ndarray
    q_f_rad: np.ndarray
    q_r_rad: np.ndarray
    sparc_q_f: float
    sparc_ref: float
    tv_ratio: float
    rms_qf_qr_rad: float
    k_violations: int = 0
    max_abs_tau_f_nm: float = 0.0


def _sparc(v: np.ndarray, fs: float) -> float:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return float(sparc(np.abs(v), fs))
        except ValueError:
            return math.nan


def _split_name(dataset: TrainingDataset, pos: int) -> str:
    return "train" if pos in dataset.split.train else "validation"


def _ref_speed(dataset: TrainingDataset, pos: int) -> tuple[float, float]:
    """(SPARC, total variation) of the measured angle within the trial (its own rate)."""
    tr = dataset.trials[pos]
    m = (dataset.angle_t_s >= tr.t_start_s) & (dataset.angle_t_s <= tr.t_end_s)
    q, t = dataset.angle_fe_rad[m], dataset.angle_t_s[m]
    if q.shape[0] < 3:
        return math.nan, math.nan
    fs = 1.0 / float(np.median(np.diff(t)))
    return _sparc(np.gradient(q, 1.0 / fs), fs), float(np.sum(np.abs(np.diff(q))))


def _finish(dataset, pos, q_ref, q_f_rows, q_r_rows, q_f_dense, q_r_dense, dq_f_dense, kv, tau):
    r0, r1 = dataset.trial_rows[pos]
    tr = dataset.trials[pos]
    sp_ref, tv_ref = _ref_speed(dataset, pos)
    tv = float(np.sum(np.abs(np.diff(q_f_dense))))
    finite = np.all(np.isfinite(q_f_dense))
    return TrialPrediction(
        position=pos,
        index=tr.index,
        axis=tr.axis,
        split=_split_name(dataset, pos),
        t_s=dataset.feature_t_s[r0:r1] + dataset.feature_config.effective_step_s,
        q_ref_rad=q_ref,
        q_f_rad=q_f_rows,
        q_r_rad=q_r_rows,
        sparc_q_f=_sparc(dq_f_dense, STEP_FS_HZ) if finite else math.nan,
        sparc_ref=sp_ref,
        tv_ratio=tv / tv_ref if tv_ref and tv_ref > 0 else math.nan,
        rms_qf_qr_rad=float(np.sqrt(np.mean((q_f_dense - q_r_dense) ** 2))),
        k_violations=int(kv),
        max_abs_tau_f_nm=float(tau),
    )


def predict_m(
    model: MModel,
    dataset: TrainingDataset,
    normalizer: Normalizer | None = None,
    positions: Sequence[int] | None = None,
    steps_per_row: int = 40,
) -> list[TrialPrediction]:
    """Method M on each trial (all by default), from rest at its first reference angle."""
    ch = list(dataset.mtu_columns)
    out = []
    for pos in positions if positions is not None else range(len(dataset.trials)):
        rows = dataset.rows([pos], normalizer)
        e = rows.e[:, ch]
        traj = simulate_batch(model, e, steps_per_row, q0_rad=float(rows.q_rad[0]))
        at = np.arange(1, e.shape[0] + 1) * steps_per_row - 1
        out.append(
            _finish(
                dataset,
                pos,
                rows.q_rad,
                traj.q_f_rad[at],
                traj.q_r_rad[at],
                traj.q_f_rad,
                traj.q_r_rad,
                traj.dq_f_rad_s,
                traj.k_violations,
                float(np.max(np.abs(traj.tau_f_nm))),
            )
        )
    return out


def predict_b(
    model: BModel,
    dataset: TrainingDataset,
    normalizer: Normalizer | None = None,
    positions: Sequence[int] | None = None,
    steps_per_row: int = 40,
) -> list[TrialPrediction]:
    """Method B on each trial: MLP q_r per window, PD + plant at 1 ms."""
    out = []
    for pos in positions if positions is not None else range(len(dataset.trials)):
        rows = dataset.rows([pos], normalizer)
        n = rows.e.shape[0]
        ctl = BController(model, q0_rad=float(rows.q_rad[0]))
        qf_d = np.empty(n * steps_per_row)
        qr_d = np.empty_like(qf_d)
        dqf_d = np.empty_like(qf_d)
        tau = 0.0
        j = 0
        for k in range(n):
            ctl.on_features(rows.e[k])
            for _ in range(steps_per_row):
                s = ctl.step(0.0)
                qf_d[j], qr_d[j], dqf_d[j] = s.q_f_rad, s.q_r_rad, s.dq_f_rad_s
                tau = max(tau, abs(s.tau_f_nm))
                j += 1
        at = np.arange(1, n + 1) * steps_per_row - 1
        out.append(_finish(dataset, pos, rows.q_rad, qf_d[at], qr_d[at], qf_d, qr_d, dqf_d, 0, tau))
    return out


def _zero_crossings(e: np.ndarray, floor: float) -> int:
    s = np.sign(np.where(np.abs(e) > floor, e, 0.0))
    s = s[s != 0]
    return int(np.count_nonzero(np.diff(s)))


def controller_response(
    model: MModel,
    e: np.ndarray,
    q0_rad: float,
    *,
    pulse_nm: float = 5.0,
    pulse_s: float = 0.1,
    window_s: float = 3.5,
    steps_per_row: int = 40,
) -> dict[str, float]:
    """One input sequence ``e`` (rows, 2): median zeta, unstable share, and the response
    of q_f - q_r to a torque pulse on the plant starting at the middle of the run."""
    jc = model.joint
    dt = model.dt_s
    free = simulate_batch(model, e, steps_per_row, q0_rad=q0_rad)
    q = free.q_r_rad
    k_eff = free.k_nm_rad - jc.g_cos_nm * np.sin(q) + jc.g_sin_nm * np.cos(q)
    ok = k_eff > 0
    zeta = free.d_nm_s_rad[ok] / (2 * np.sqrt(k_eff[ok] * jc.inertia_kg_m2))
    n = len(free)
    i0 = n // 2
    tau = np.zeros(n)
    tau[i0 : min(i0 + round(pulse_s / dt), n)] = pulse_nm
    hit = simulate_batch(model, e, steps_per_row, tau_ext=tau, q0_rad=q0_rad)
    err = (hit.q_f_rad - hit.q_r_rad)[i0 : min(i0 + round(window_s / dt), n)]
    finite = bool(np.all(np.isfinite(err)))
    peak = float(np.max(np.abs(err))) if finite else math.inf
    return {
        "zeta_median": float(np.median(zeta)) if zeta.size else math.nan,
        "unstable_fraction": float(np.mean(~ok)),
        "peak_rad": peak,
        "sign_changes": float(_zero_crossings(err, 0.1 * peak)) if finite else math.nan,
    }


def impedance_m(
    model: MModel,
    dataset: TrainingDataset,
    normalizer: Normalizer | None = None,
    positions: Sequence[int] | None = None,
    *,
    pulse_nm: float = 5.0,
    pulse_s: float = 0.1,
    window_s: float = 3.5,
    steps_per_row: int = 40,
) -> dict[str, Any]:
    """``controller_response`` on every trial (module docstring): the median of the
    trials' zeta, the means of the rest."""
    ch = list(dataset.mtu_columns)
    res = []
    for pos in positions if positions is not None else range(len(dataset.trials)):
        rows = dataset.rows([pos], normalizer)
        res.append(
            controller_response(
                model,
                rows.e[:, ch],
                float(rows.q_rad[0]),
                pulse_nm=pulse_nm,
                pulse_s=pulse_s,
                window_s=window_s,
                steps_per_row=steps_per_row,
            )
        )
    zetas = [r["zeta_median"] for r in res if math.isfinite(r["zeta_median"])]
    return {
        "zeta_median": float(np.median(zetas)) if zetas else None,
        "unstable_step_fraction": _mean([r["unstable_fraction"] for r in res]),
        "perturbation": {
            "pulse_nm": pulse_nm,
            "pulse_s": pulse_s,
            "peak_abs_q_f_minus_q_r_rad": _mean([r["peak_rad"] for r in res]),
            "sign_changes_in_window": _mean([r["sign_changes"] for r in res]),
            "diverged_trials": sum(1 for r in res if not math.isfinite(r["peak_rad"])),
            "window_s": window_s,
        },
    }


def impedance_b(model: BModel) -> dict[str, Any]:
    """The PD law's damping ratio (constant gains; gravity slope ignored)."""
    return {"zeta": model.gains.damping_ratio(model.joint.inertia_kg_m2)}


def _rmse(preds: Sequence[TrialPrediction], attr: str, split: str | None) -> float | None:
    sel = [p for p in preds if split is None or p.split == split]
    if not sel:
        return None
    err = np.concatenate([getattr(p, attr) - p.q_ref_rad for p in sel])
    return float(np.sqrt(np.mean(err * err)))


def _mean(values: list[float]) -> float | None:
    v = [x for x in values if math.isfinite(x)]
    return float(np.mean(v)) if v else None


def summarize(preds: Sequence[TrialPrediction]) -> dict[str, Any]:
    """RMSE of q_f and q_r per split, and the smoothness measures (means over trials)."""
    out: dict[str, Any] = {}
    for split in ("train", "validation", None):
        key = split or "all"
        out[key] = {
            "rmse_q_f_rad": _rmse(preds, "q_f_rad", split),
            "rmse_q_r_rad": _rmse(preds, "q_r_rad", split),
            "n_trials": sum(1 for p in preds if split is None or p.split == split),
        }
    out["smoothness"] = {
        "sparc_q_f_mean": _mean([p.sparc_q_f for p in preds]),
        "sparc_reference_mean": _mean([p.sparc_ref for p in preds]),
        "tv_ratio_q_f_mean": _mean([p.tv_ratio for p in preds]),
        "rms_q_f_minus_q_r_rad": _mean([p.rms_qf_qr_rad for p in preds]),
        "k_violation_steps": int(sum(p.k_violations for p in preds)),
    }
    return out


def trivial_rmse(dataset: TrainingDataset, mean_rad: float | None = None) -> dict[str, Any]:
    """RMSE of the trivial predictor (the training-mean angle) per split."""
    m = dataset.trivial_prediction_rad() if mean_rad is None else mean_rad
    res: dict[str, Any] = {"mean_angle_rad": m}
    for key in ("train", "validation", "all"):
        q = dataset.rows(key).q_rad  # type: ignore[arg-type]
        res[key] = {"rmse_rad": float(np.sqrt(np.mean((q - m) ** 2)))}
    return res
