"""A coarser training step (MSettings.step_ms, [training.m] step_ms): the settings, the
framework at that step, the cost against the kernel run by hand, and a model trained
with it evaluated at 1 ms (the offline evaluation and the live controller agree)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from server.intent import MConfig, build_m_model
from server.kernels import MController, cost_batch, simulate_batch
from server.kernels import _layout as lay
from server.mtu import ActivationConfig
from server.mtu import equations as eq
from server.participants import synthesize_dataset
from server.protocol import load_protocol
from server.training import (
    MObjective,
    MSettings,
    TrainingSettingsError,
    load_dataset,
    load_m,
    m_rows,
    parameter_space,
    start_coordinates,
    train_m,
    training_config,
    training_settings,
)

PROTOCOLS = Path(__file__).resolve().parents[2] / "protocols"


@pytest.fixture(scope="module")
def paper():
    return load_protocol(PROTOCOLS / "paper.toml")


@pytest.fixture(scope="module")
def able(paper, tmp_path_factory: pytest.TempPathFactory):
    """A short able dataset (3 + 3 repetitions of the virtual participant, seed 5):
    4 training trials, 2 validation trials, about 50 s of movement."""
    acq = paper.acquisition.model_copy(update={"fe_repetitions": 3, "urd_repetitions": 3})
    folder = tmp_path_factory.mktemp("able") / "ds"
    synthesize_dataset(folder, 5, "able", paper.model_copy(update={"acquisition": acq}))
    return load_dataset(folder)


def test_step_setting_is_validated() -> None:
    assert MSettings().step_ms == 1.0
    assert MSettings(step_ms=8).step_ms == 8.0
    for bad in (0.0, -1.0, 3.0, 2.5, 20.0, math.inf):
        with pytest.raises(ValidationError, match="step_ms"):
            MSettings(step_ms=bad)


def test_protocol_step_reaches_the_settings(paper) -> None:
    ms, _ = training_settings(paper, threads=2)
    assert ms.step_ms == paper.training.m.step_ms
    m = paper.training.m.model_copy(update={"step_ms": 1.0})
    one = paper.model_copy(update={"training": paper.training.model_copy(update={"m": m})})
    assert training_settings(one, threads=2)[0].step_ms == 1.0


def test_training_config_keeps_the_time_constants() -> None:
    base = MConfig()
    assert training_config(base, 1.0) is base
    c = training_config(base, 4.0)
    a0, a = base.activation, c.activation
    assert c.dt_s == 0.004 and a.gamma_dt_s == 0.004
    # each real pole p = -gamma: the same time constant -dt / ln(p) at either step
    for g0, g in ((a0.gamma1, a.gamma1), (a0.gamma2, a.gamma2)):
        assert -0.004 / math.log(-g) == pytest.approx(-0.001 / math.log(-g0), rel=1e-12)
    # everything else is the base's
    same = {k: v for k, v in c.model_dump().items() if k not in ("dt_s", "activation")}
    assert same == {k: v for k, v in base.model_dump().items() if k not in ("dt_s", "activation")}
    # the delay is counted in steps: 8 model steps are 2 of 4 ms; 6 are not whole
    delayed = base.model_copy(update={"activation": a0.model_copy(update={"delay_steps": 8})})
    assert training_config(delayed, 4.0).activation.delay_steps == 2
    odd = base.model_copy(update={"activation": a0.model_copy(update={"delay_steps": 6})})
    with pytest.raises(TrainingSettingsError, match="delay"):
        training_config(odd, 4.0)
    first = base.model_copy(update={"activation": ActivationConfig(kind="first_order")})
    assert training_config(first, 8.0).activation == first.activation


def test_objective_refuses_a_step_that_disagrees_with_the_model(able, paper) -> None:
    ms, _ = training_settings(paper, threads=1)
    space = parameter_space(paper.training.m.bounds, ms.base)
    coarse = build_m_model(training_config(ms.base, 4.0))
    with pytest.raises(ValueError, match="disagrees with the model's dt_s"):
        MObjective(coarse, m_rows(able, "train"), space, threads=1, steps_per_row=40)


def test_coarse_cost_equals_the_kernel_run_by_hand(able, paper) -> None:
    ms, _ = training_settings(paper, threads=1)
    space = parameter_space(paper.training.m.bounds, ms.base)
    x = start_coordinates(ms.start, space, ms.base)
    coarse = build_m_model(training_config(ms.base, 8.0))
    rows = m_rows(able, "train")
    with MObjective(coarse, rows, space, threads=2) as obj:
        raw = obj.raw(space.to_p(x))
        parts = obj.parts(x)
    assert obj.steps_per_row == 5
    by_hand = cost_batch(coarse, rows.e, rows.q_rad, rows.trial_start, 5, space.to_p(x))
    np.testing.assert_allclose(raw, by_hand, rtol=1e-12, atol=0)
    # and from the trajectories, trial by trial, each from rest at its first angle
    sse, n = 0.0, 0
    model = build_m_model(training_config(space.config(x, ms.base), 8.0))
    for k in range(len(rows.trial_start) - 1):
        s = slice(rows.trial_start[k], rows.trial_start[k + 1])
        traj = simulate_batch(model, rows.e[s], 5, q0_rad=float(rows.q_rad[s][0]))
        sse += float(np.sum((traj.q_f_rad[4::5] - rows.q_rad[s]) ** 2))
        n += s.stop - s.start
    assert parts.rmse_qf_rad == pytest.approx(math.sqrt(sse / n), rel=1e-12)
    assert raw[lay.C_N] == n


# Tolerance on the 1 ms validation RMSE of a model trained at the protocol's coarse step
# against the one trained at 1 ms (same data, seed and budget), relative. Source: the
# 5000-evaluation runs on the able dataset (benchmarks/RESULTS.md, "Training step",
# 2026-12-23): 8 ms against 1 ms per seed -1.4, +3.3, +4.4 % (means 0.1218 against
# 0.1194 rad, +2.0 %), while the 1 ms runs themselves span 5.8 % across seeds 0-2.
# 6 %: the step may move the answer by about what a change of seed does, no more.
# The test can fail: with the activation filter's gammas left at their 1 ms values
# (no pole matching) the same training gives 0.1212 against 0.1430 rad (-15 %).
TOL_REL = 0.06
BUDGET = 100  # a few seconds; the annealer improves on the start file within it


@pytest.fixture(scope="module")
def pair(able, paper):
    """(1 ms model document, protocol-step model document), seed 0, BUDGET evaluations."""
    ms, _ = training_settings(paper, threads=2)
    anneal = ms.anneal.model_copy(update={"max_evaluations": BUDGET})
    docs = []
    for step in (1.0, paper.training.m.step_ms):
        s = ms.model_copy(update={"anneal": anneal, "step_ms": step})
        docs.append(train_m(able, paper.training.m.bounds, s))
    return docs


def test_coarse_training_is_within_the_tolerance_at_1_ms(pair, paper) -> None:
    fine, coarse = pair
    step = paper.training.m.step_ms
    assert step > 1.0  # the shipped default is a coarse step (paper.toml says why)
    for doc in pair:  # both trainings moved from the start file
        assert min(doc["history"]["costs"]) < doc["history"]["costs"][0]
    v1 = fine["evaluation"]["validation"]["rmse_q_f_rad"]
    vc = coarse["evaluation"]["validation"]["rmse_q_f_rad"]
    assert abs(vc - v1) <= TOL_REL * v1, (vc, v1)
    rec = coarse["optimiser"]["training_step"]
    assert (rec["step_ms"], rec["steps_per_row"]) == (step, round(40 / step))
    assert rec["model_dt_s"] == 0.001 and rec["training_dt_s"] == step / 1000
    assert coarse["config"]["dt_s"] == 0.001  # the stored model runs at 1 ms
    assert (rec["newton_tol_m"], rec["stored_newton_tol_m"]) == (eq.BE_TOL_M, eq.BE_TOL_M)
    at = coarse["evaluation"]["at_training_step"]
    # the annealer's best cost used the training's Newton tolerance, the stored one the
    # framework's (server.mtu._implicit: l_CE within 6e-8 m, costs ~1e-7 relative)
    assert at["step_ms"] == step
    assert at["train"]["cost"] == pytest.approx(coarse["history"]["best_cost"], rel=1e-6)
    assert "at_training_step" not in fine["evaluation"]
    assert fine["optimiser"]["training_step"]["steps_per_row"] == 40


def test_stored_figures_are_the_1_ms_ones(pair, able, paper) -> None:
    _, coarse = pair
    model, _ = load_m(coarse)
    space = parameter_space(paper.training.m.bounds, model.config)
    x = space.from_p(model.p)
    for split in ("train", "validation"):
        with MObjective(model, m_rows(able, split), space, threads=1) as obj:
            parts = obj.parts(x)
        assert obj.steps_per_row == 40
        stored = coarse["evaluation"][split]
        for key, value in parts.to_dict().items():
            if isinstance(value, float):
                assert value == pytest.approx(stored[key], rel=1e-12), key
    with MObjective(model, m_rows(able, "train"), space, threads=1) as obj:
        tau = obj.parts(x).max_abs_tau_f_nm
    assert coarse["training_max_abs_tau_f_nm"] == pytest.approx(tau, rel=1e-12)


def test_coarse_trained_model_in_the_1_ms_live_loop(pair, able) -> None:
    # The live controller (MController, the model's 1 ms step) on the validation
    # trials, each from rest under its first feature row, every row held 40 ms:
    # the RMSE the training stored for 1 ms.
    _, coarse = pair
    model, _ = load_m(coarse)
    ext, flex = able.mtu_columns
    err = []
    for pos in able.split.validation:
        rows = able.rows([pos])
        ctl = MController(model, extensor=ext, flexor=flex)
        ctl.reset(float(rows.q_rad[0]), e_rest=(rows.e[0, ext], rows.e[0, flex]))
        for row, q_ref in zip(rows.e, rows.q_rad, strict=True):
            ctl.on_features(row)
            for _ in range(40):
                q_f = ctl.step(0.0).q_f_rad
            err.append(q_f - q_ref)
    live = math.sqrt(float(np.mean(np.square(err))))
    assert model.dt_s == ctl.dt_s == 0.001
    assert live == pytest.approx(coarse["evaluation"]["validation"]["rmse_q_f_rad"], rel=1e-12)
