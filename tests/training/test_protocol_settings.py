"""training_settings: a protocol's [training] section -> MSettings and BSettings."""

from __future__ import annotations

from pathlib import Path

import pytest

from server.protocol import load_protocol
from server.training import AnnealSettings, BSettings, MSettings, training_settings
from server.training._anneal import preset

PROTOCOLS = Path(__file__).resolve().parents[2] / "protocols"


@pytest.fixture(scope="module")
def paper():
    return load_protocol(PROTOCOLS / "paper.toml")


def test_paper_protocol_gives_its_own_numbers(paper) -> None:
    ms, bs = training_settings(paper, threads=2)
    assert isinstance(ms, MSettings) and isinstance(bs, BSettings)
    m, b = paper.training.m, paper.training.b
    a = ms.anneal
    assert (a.max_evaluations, a.max_iterations) == (m.max_evaluations, m.max_iterations)
    assert a.seed == m.seed and ms.signal == m.cost_signal and ms.threads == 2
    # the annealing starts where the protocol says (paper.toml: the shipped start file)
    assert m.start is not None and ms.start == m.start
    no_start = paper.model_copy(
        update={"training": paper.training.model_copy(
            update={"m": m.model_copy(update={"start": None})})}
    )  # fmt: skip
    assert training_settings(no_start, threads=2)[0].start is None
    # paper.toml picks the "default" schedule (the paper's T0 = 300 on the unit box
    # samples uniformly, docs/training.md §4): the CLI's tuned visit and temperature.
    assert m.anneal_preset == "default"
    tuned = preset("default")
    assert (a.visit, a.initial_temperature, a.reanneal_interval) == (
        tuned.visit,
        tuned.initial_temperature,
        tuned.reanneal_interval,
    )
    assert bs.hidden_layer_sizes == tuple(b.hidden_layer_sizes)
    assert (bs.activation, bs.solver, bs.alpha) == (b.activation, b.solver, b.alpha)
    assert (bs.learning_rate_init, bs.max_iter) == (b.learning_rate_init, b.max_iter)
    assert bs.early_stopping == b.early_stopping and bs.seed == b.seed


def test_paper_preset_maps_the_protocol_numbers(paper) -> None:
    m = paper.training.m.model_copy(
        update={"anneal_preset": "paper", "initial_temperature": 250.0, "reanneal_interval": 40}
    )
    p = paper.model_copy(update={"training": paper.training.model_copy(update={"m": m})})
    a = training_settings(p, threads=1)[0].anneal
    assert (a.initial_temperature, a.reanneal_interval) == (250.0, 40)
    # The annealer's other settings stay the paper's mapping (visit 2.62, accept -5).
    assert (a.visit, a.accept) == (AnnealSettings().visit, AnnealSettings().accept)


def test_unknown_preset_is_refused(paper) -> None:
    data = paper.training.m.model_dump()
    data["anneal_preset"] = "fast"
    with pytest.raises(ValueError, match="anneal_preset"):
        type(paper.training.m).model_validate(data)


def test_changed_numbers_are_followed(paper) -> None:
    m = paper.training.m.model_copy(
        update={"max_evaluations": 123, "seed": 7, "cost_signal": "q_r"}
    )
    b = paper.training.b.model_copy(update={"history_windows": 3, "hidden_layer_sizes": (8,)})
    p = paper.model_copy(update={"training": paper.training.model_copy(update={"m": m, "b": b})})
    ms, bs = training_settings(p, threads=1)
    assert ms.anneal.max_evaluations == 123 and ms.anneal.seed == 7
    assert ms.signal == "q_r" and ms.threads == 1
    # history_windows past windows are stacked onto the current one.
    assert bs.n_lags == 4 and bs.hidden_layer_sizes == (8,)


def test_threads_are_validated(paper) -> None:
    with pytest.raises(ValueError, match="threads"):
        training_settings(paper, threads=0)
