"""Start points of M's annealing: coordinates, errors, start files, training from one."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pydantic
import pytest

from server.intent import MConfig, build_m_model
from server.protocol import load_bounds, load_start
from server.training import (
    MObjective,
    MSettings,
    TrainingSettingsError,
    load_dataset,
    m_rows,
    parameter_space,
    read_start,
    start_coordinates,
    start_from_model,
    start_toml,
    train_m,
)
from server.training._anneal import TUNED

BOUNDS = Path(__file__).resolve().parents[2] / "protocols" / "mtu_bounds.toml"


def _doc(config: MConfig) -> dict:
    return {"method": "M", "config": config.model_dump(mode="json"), "dataset": {"sha256": "ab"}}


def _config(**extensor: float) -> MConfig:
    base = MConfig()
    ext = base.extensor.model_copy(update=extensor)
    return base.model_copy(update={"extensor": ext})


@pytest.fixture(scope="module")
def space():
    return parameter_space(load_bounds(BOUNDS), MConfig())


def test_a_start_maps_to_the_coordinates_of_its_parameters(space) -> None:
    cfg = _config(nu_ce_des=2.0)
    x = start_coordinates(start_from_model(_doc(cfg), "t"), space, MConfig())
    assert np.allclose(x, space.from_p(build_m_model(cfg).p), atol=1e-12)
    i = space.labels.index("extensor.nu_ce_des")
    assert x[i] == pytest.approx((2.0 - 1.2) / (3.0 - 1.2))  # Table 1: 1.2 .. 3.0


def test_a_start_outside_the_searched_box_is_an_error_naming_the_parameter(space) -> None:
    start = start_from_model(_doc(_config(A_rel0=0.5)), "too fast")  # Table 1: 0.1 .. 0.4
    with pytest.raises(
        TrainingSettingsError, match=r"too fast.*extensor\.A_rel0 \(box coordinate 1\.333"
    ):
        start_coordinates(start, space, MConfig())


def test_start_files_round_trip_and_model_files_are_read(tmp_path: Path) -> None:
    start = start_from_model(_doc(_config(F_max=4321.123456789)), 'a "quoted" source')
    path = tmp_path / "s.toml"
    path.write_text(start_toml(start))
    assert load_start(path) == start == read_start(path)
    model = tmp_path / "m.json"
    model.write_text(json.dumps(_doc(_config(F_max=4321.123456789))))
    assert read_start(model).extensor == start.extensor
    model.write_text(json.dumps({"method": "B"}))
    with pytest.raises(TrainingSettingsError, match="not an M model file"):
        read_start(model)


def test_training_starts_at_the_start_point_and_records_it(tiny_dataset: Path, space) -> None:
    ds = load_dataset(tiny_dataset)
    start = start_from_model(_doc(_config(nu_ce_des=2.0, A_rel0=0.2)), "a test start")
    s = MSettings(anneal=TUNED.model_copy(update={"max_evaluations": 12}), start=start)
    doc = train_m(ds, load_bounds(BOUNDS), s)
    x0 = space.from_p(build_m_model(MConfig()).p)
    # the history is the annealer's cost: at the settings' Newton tolerance
    kw = {"x_ref": x0, "newton_tol_m": s.newton_tol_m}
    with MObjective(build_m_model(MConfig()), m_rows(ds, "train"), space, **kw) as obj:
        at_start = obj(start_coordinates(start, space, MConfig()))
        at_default = obj(x0)
    assert at_start != at_default
    assert doc["history"]["costs"][0] == pytest.approx(at_start, rel=1e-12)  # x0 comes first
    rec = doc["optimiser"]["start"]
    assert rec["kind"] == "file" and rec["source"] == "a test start"
    assert rec["extensor"]["nu_ce_des"] == 2.0
    plain = train_m(ds, load_bounds(BOUNDS), s.model_copy(update={"start": None}))
    assert plain["history"]["costs"][0] == pytest.approx(at_default, rel=1e-12)
    assert plain["optimiser"]["start"]["kind"] == "default"


def test_a_start_and_a_random_start_exclude_each_other() -> None:
    start = start_from_model(_doc(MConfig()), "t")
    with pytest.raises(pydantic.ValidationError, match="exclude each other"):
        MSettings(anneal=TUNED.model_copy(update={"start": "random"}), start=start)
