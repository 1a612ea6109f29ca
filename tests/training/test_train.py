"""train_m / train_b on the tiny dataset: documents, determinism, JSON round trips."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from server.intent import BController, MlpWeights, simulate
from server.intent._io import load_m_config
from server.mtu import equations as eq
from server.protocol import load_bounds
from server.training import (
    BSettings,
    MSettings,
    dumps,
    export_mlp,
    fit_mlp,
    lagged,
    load_b,
    load_dataset,
    load_m,
    read_model,
    train_b,
    train_m,
    write_model,
)
from server.training._anneal import TUNED

BOUNDS = Path(__file__).resolve().parents[2] / "protocols" / "mtu_bounds.toml"
WALL = re.compile(r'^ "wall_time_s": .*$', re.M)


def _m_settings(seed: int = 0, n: int = 60, signal: str = "q_f") -> MSettings:
    return MSettings(
        signal=signal, anneal=TUNED.model_copy(update={"seed": seed, "max_evaluations": n})
    )  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def ds(tiny_dataset: Path):
    return load_dataset(tiny_dataset)


@pytest.fixture(scope="module")
def m_doc(ds):
    return train_m(ds, load_bounds(BOUNDS), _m_settings())


def test_m_document(m_doc, ds, tmp_path: Path) -> None:
    assert m_doc["method"] == "M" and m_doc["signal"] == "q_f" and m_doc["seed"] == 0
    assert m_doc["optimiser"]["evaluations"] == 60 == len(m_doc["history"]["costs"])
    assert m_doc["dataset"]["sha256"] == ds.sha256
    assert m_doc["dataset"]["split"]["train_trials"] == [ds.trials[i].index for i in ds.split.train]
    assert m_doc["bounds"]["deviations"] and len(m_doc["bounds"]["searched"]) == 36
    assert m_doc["history"]["best_cost"] == min(m_doc["history"]["costs"])
    # The history is the annealer's cost, the stored figure the framework's: both at
    # BE_TOL_M by default, so equal (test_m_newton_tolerance_setting: the looser one).
    assert m_doc["evaluation"]["train"]["cost"] == m_doc["history"]["best_cost"]
    for key in ("rmse_q_f_rad", "rmse_q_r_rad"):
        assert m_doc["evaluation"]["validation"][key] > 0
    assert set(m_doc["versions"]) >= {"numpy", "scipy", "numba", "scikit_learn"}
    path = write_model(m_doc, tmp_path / "m.json")
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    # The simulate CLI's loader reads a trained model file as its MConfig.
    cfg = load_m_config(path)
    model, norm = load_m(read_model(path))
    np.testing.assert_array_equal(model.p[0], cfg.extensor.as_array())
    assert norm == ds.normalizer
    simulate(model, np.full((3, 2), 0.1), 40)


def test_m_same_seed_same_bytes_except_wall_time(m_doc, ds) -> None:
    again = train_m(ds, load_bounds(BOUNDS), _m_settings())
    a, b = dumps(m_doc), dumps(again)
    assert WALL.search(a) and WALL.sub("", a) == WALL.sub("", b)
    other = train_m(ds, load_bounds(BOUNDS), _m_settings(seed=1))
    assert other["history"]["costs"] != m_doc["history"]["costs"]


def test_m_newton_tolerance_setting(m_doc, ds) -> None:
    # default: the framework's own step (exact), so the annealer's best cost is the
    # stored one bit for bit; BE_TOL_TRAIN_M (opt-in): looser, recorded, close to it
    assert MSettings().newton_tol_m == eq.BE_TOL_M
    assert m_doc["optimiser"]["training_step"]["newton_tol_m"] == eq.BE_TOL_M
    assert m_doc["evaluation"]["train"]["cost"] == m_doc["history"]["best_cost"]
    s = _m_settings().model_copy(update={"newton_tol_m": eq.BE_TOL_TRAIN_M})
    doc = train_m(ds, load_bounds(BOUNDS), s)
    assert doc["optimiser"]["training_step"]["newton_tol_m"] == eq.BE_TOL_TRAIN_M
    # a poor untrained model: 5.6e-6 relative measured, hence 1e-4
    best = doc["history"]["best_cost"]
    assert doc["evaluation"]["train"]["cost"] == pytest.approx(best, rel=1e-4)
    with pytest.raises(ValueError, match="newton_tol_m"):
        MSettings(newton_tol_m=1e-3)


def test_m_q_r_ablation_records_its_signal(ds) -> None:
    doc = train_m(ds, load_bounds(BOUNDS), _m_settings(n=30, signal="q_r"))
    assert doc["signal"] == "q_r"
    assert doc["evaluation"]["train"]["cost"] >= doc["evaluation"]["train"]["rmse_q_r_rad"]


def test_mlp_json_round_trip_equals_sklearn() -> None:
    from sklearn.neural_network import MLPRegressor

    rng = np.random.default_rng(0)
    x = rng.uniform(size=(300, 16))
    y = np.sin(3 * x[:, 0]) + x[:, 5] ** 2
    xm, xs = x.mean(axis=0), x.std(axis=0)
    ym, ys = float(y.mean()), float(y.std())
    for act in ("relu", "tanh", "logistic"):
        mlp = MLPRegressor(hidden_layer_sizes=(12, 7), activation=act, max_iter=200, random_state=0)
        mlp.fit((x - xm) / xs, (y - ym) / ys)
        w = export_mlp(mlp, xm, xs, ym, ys, n_lags=2)
        back = MlpWeights.from_dict(json.loads(json.dumps(w.to_dict())))
        ref = mlp.predict((x - xm) / xs) * ys + ym
        assert np.max(np.abs(back.predict(x) - ref)) <= 1e-12


def test_lags_are_stacked_within_trials(ds) -> None:
    rows = ds.rows("train")
    z = lagged(rows, 3)
    assert z.shape == (rows.e.shape[0], 24)
    s1 = rows.trial_start[1]
    np.testing.assert_array_equal(z[s1, 8:16], rows.e[s1])  # no row of the previous trial
    np.testing.assert_array_equal(z[s1 + 2, 16:24], rows.e[s1])


@pytest.fixture(scope="module")
def b_doc(ds):
    return train_b(ds, BSettings(hidden_layer_sizes=(16,), max_iter=300, n_lags=2))


def test_b_document_and_loading(b_doc, ds, tmp_path: Path) -> None:
    assert b_doc["method"] == "B" and b_doc["gains"]["damping"] == "paper"
    assert b_doc["gains"]["d_b_nm_s_rad"] == pytest.approx(5.0)  # sqrt(K_B / 4), K_B = 100
    assert b_doc["training"]["sklearn"]["export_max_abs_deviation_rad"] <= 1e-12
    path = write_model(b_doc, tmp_path / "b.json")
    model, norm = load_b(read_model(path))
    assert model.mlp.n_lags == 2 and norm == ds.normalizer
    ctl = BController(model)
    ctl.on_features(ds.rows("validation").e[0])
    assert np.isfinite(ctl.step(0.0).q_f_rad)
    assert b_doc["training_max_abs_tau_f_nm"] > 0


def test_b_deterministic(b_doc, ds) -> None:
    again = train_b(ds, BSettings(hidden_layer_sizes=(16,), max_iter=300, n_lags=2))
    assert WALL.sub("", dumps(again)) == WALL.sub("", dumps(b_doc))


def test_b_learns_the_tiny_mapping(ds) -> None:
    mlp, info = fit_mlp(ds, BSettings(hidden_layer_sizes=(32,), max_iter=500))
    rows = ds.rows("validation")
    err = mlp.predict(rows.e) - rows.q_rad
    trivial = rows.q_rad - ds.trivial_prediction_rad()
    # The generator makes ch4/ch8 envelopes proportional to extension/flexion.
    assert np.sqrt(np.mean(err**2)) < 0.5 * np.sqrt(np.mean(trivial**2))
    assert info["n_training_rows"] == ds.rows("train").e.shape[0]


def test_model_file_errors(tmp_path: Path) -> None:
    from server.training import ModelFileError

    bad = tmp_path / "x.json"
    bad.write_text('{"method": "X"}')
    with pytest.raises(ModelFileError, match="method"):
        read_model(bad)
    with pytest.raises(ModelFileError, match="no such"):
        read_model(tmp_path / "missing.json")
    with pytest.raises(ModelFileError, match="mlp"):
        load_b({"method": "B", "normalizer": {"max_per_channel": [1.0]}})


def test_m_parallel_chains_record_each_chain(ds) -> None:
    s = _m_settings(n=40).model_copy(update={"restarts": 2})
    a = train_m(ds, load_bounds(BOUNDS), s)
    b = train_m(ds, load_bounds(BOUNDS), s)
    assert WALL.sub("", dumps(a)) == WALL.sub("", dumps(b))
    chains = a["history"]["chains"]
    assert [c["evaluations"] for c in chains] == [20, 20]
    assert a["history"]["best_cost"] == min(c["best_cost"] for c in chains)
    assert a["optimiser"]["restarts"] == 2 and a["optimiser"]["evaluations"] == 40
