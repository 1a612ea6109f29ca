"""The demo's parts: TOML writer, protocol, participants, progress/ETA, settings check."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from server.demo import (
    DemoConfig,
    DemoSettingsError,
    ProgressPrinter,
    demo_protocol,
    participant_specs,
    study_blocks,
    write_protocol,
)
from server.demo._participant import DemoPaths
from server.demo._run import _check_config
from server.demo._toml import dumps
from server.training import training_settings

# Any text TOML can hold: no lone surrogates (they have no UTF-8 encoding at all).
text = st.text(st.characters(blacklist_categories=("Cs",)), max_size=20)
keys = st.text("abcdefghijklmnopqrstuvwxyz_- .", min_size=1, max_size=8) | text.filter(bool)
scalars = (
    st.booleans()
    | st.integers(-(2**62), 2**62)
    | st.floats(allow_nan=False, allow_infinity=False)
    | text
)
values = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(keys, inner, max_size=4),
    max_leaves=12,
)


@settings(deadline=None, max_examples=100)
@given(st.dictionaries(keys, values, max_size=6))
def test_toml_writer_round_trips_through_tomllib(doc: dict) -> None:
    # tomllib (the standard library's reader) is the reference for what the text means.
    assert tomllib.loads(dumps(doc)) == doc


def test_toml_writer_leaves_out_none() -> None:
    assert tomllib.loads(dumps({"a": None, "t": {"x": None, "y": [1, None, 2]}})) == {
        "t": {"y": [1, 2]}
    }


def _cfg(tmp_path: Path, **kw) -> DemoConfig:
    return DemoConfig(out=tmp_path, **kw)


def test_demo_protocol_keeps_the_study_blocks_of_the_paper(tmp_path: Path) -> None:
    p = demo_protocol(_cfg(tmp_path, trials_per_block=8, evaluations=123))
    # protocols/paper.toml: M free, M field, B free, B field after dropping familiarisation.
    assert [(b.method, b.kind) for b in p.blocks] == [
        ("M", "free_space"), ("M", "force_field"), ("B", "free_space"), ("B", "force_field")
    ]  # fmt: skip
    assert [b.n_trials(len(p.targets)) for b in p.blocks] == [8, 8, 8, 8]
    assert study_blocks(p) == [0, 1, 2, 3]
    assert p.training.m.max_evaluations == 123
    assert p.task.timeout_s == 30.0 and p.task.dwell_s == 3.0  # the paper's task
    path = write_protocol(p, tmp_path / "protocols")
    assert path.name == "demo-study.toml"
    ms, bs = training_settings(p, threads=1)
    assert ms.anneal.max_evaluations == 123 and ms.threads == 1
    assert bs.hidden_layer_sizes == tuple(p.training.b.hidden_layer_sizes)


def test_trials_per_block_must_be_a_multiple_of_the_targets(tmp_path: Path) -> None:
    with pytest.raises(DemoSettingsError, match="trials-per-block: 6 is not a multiple of the 4"):
        demo_protocol(_cfg(tmp_path, trials_per_block=6))


def test_task_overrides_are_validated(tmp_path: Path) -> None:
    with pytest.raises(DemoSettingsError, match="demo protocol"):
        demo_protocol(_cfg(tmp_path, task={"timeout_s": -1.0}))


def test_participants_codes_seeds_and_strategies(tmp_path: Path) -> None:
    specs = participant_specs(_cfg(tmp_path, participants=3, seed=2))
    assert [(s.number, s.code, s.profile, s.seed) for s in specs] == [
        (1, "VA01", "able", 2001), (2, "VA02", "able", 2002), (3, "VA03", "able", 2003),
        (4, "VT01", "amputee", 2004),
    ]  # fmt: skip
    assert [s.strategy for s in specs] == [
        "adapts_impedance", "keeps_low", "adapts_impedance", "adapts_impedance"
    ]  # fmt: skip
    only = participant_specs(_cfg(tmp_path, participants=2, amputee=False, strategy="keeps_low"))
    assert [s.strategy for s in only] == ["keeps_low", "keeps_low"]
    paper = demo_protocol(_cfg(tmp_path, px_per_deg=None))  # the base protocol's scale
    assert specs[0].source_settings(paper) == {
        "profile": "able",
        "seed": 2001,
        "strategy": "adapts_impedance",
        "contact_deg": pytest.approx(1.4),  # paper.toml: (8 + 6) dp at 10 px/deg
        "start_deg": 0.0,
    }


def test_the_participant_judges_the_target_like_the_task(tmp_path: Path) -> None:
    """The virtual participant's contact distance (when it sees the cursor "in") and its
    rest position come from the study's protocol, so they follow its pixel scale, radii
    and start: at 5 px/deg the circles of paper.toml touch 2.8 deg apart."""
    from server.participants import make_virtual_source
    from server.task import reaching_config

    base = demo_protocol(_cfg(tmp_path))
    protocol = base.model_copy(
        update={
            "screen": base.screen.model_copy(update={"px_per_deg": 5.0}),
            "task": base.task.model_copy(update={"start_deg": 10.0}),
        }
    )
    spec = participant_specs(_cfg(tmp_path, participants=1, amputee=False))[0]
    source = make_virtual_source(spec.source_settings(protocol))
    task = reaching_config(protocol)
    assert source.contact_rad == pytest.approx(
        task.contact_distance_px / task.px_per_rad, rel=1e-12
    )
    assert math.degrees(source.contact_rad) == pytest.approx(2.8)
    assert source.start_rad == pytest.approx(task.start_rad)


def test_progress_eta_from_measured_training_and_trial_times(tmp_path: Path) -> None:
    specs = participant_specs(_cfg(tmp_path, participants=2, amputee=False))
    now = [0.0]
    lines: list[str] = []
    p = ProgressPrinter(specs, trials_per_participant=10, workers=1, say=lines.append,
                        clock=lambda: now[0])  # fmt: skip
    p({"kind": "stage", "code": "VA01", "stage": "training M"})
    now[0] = 20.0  # M and B trained in 20 s: 10 s each
    p({"kind": "block", "code": "VA01", "block": "M free space", "trials": 5})
    assert p.eta_s() is None  # no trial timed yet
    for _ in range(4):
        now[0] += 2.0  # 2 s per trial
        p({"kind": "trial", "code": "VA01", "block_index": 0, "trial_index": 0,
           "trials_in_block": 5, "outcome": "success", "elapsed_s": 4.0})  # fmt: skip
    # Left: VA01 6 trials (12 s); VA02 2 trainings (20 s) and 10 trials (20 s).
    assert p.eta_s() == pytest.approx(52.0)
    assert "participant 1 of 2 (VA01): block 0 trial 1/5 success (4.0 s)" in lines[-1]
    assert "ETA 52 s" in lines[-1]
    # Two workers, but once VA02 is done VA01's 12 s cannot be shared.
    p.workers = 2
    assert p.eta_s() == pytest.approx(26.0)
    p({"kind": "participant_done", "code": "VA02", "outcome": {}})
    assert p.eta_s() == pytest.approx(12.0)


def test_continuing_with_other_settings_is_refused(tmp_path: Path) -> None:
    paths = DemoPaths(tmp_path)
    _check_config(_cfg(tmp_path, trials_per_block=4), paths)
    _check_config(_cfg(tmp_path, trials_per_block=4, workers=1), paths)  # workers may differ
    with pytest.raises(DemoSettingsError, match="trials_per_block"):
        _check_config(_cfg(tmp_path, trials_per_block=8), paths)


def test_cli_rejects_bad_options(tmp_path: Path, capsys) -> None:
    from server.cli import main

    assert main(["demo", "--out", str(tmp_path), "--trials-per-block", "5"]) == 2
    assert "--trials-per-block" in capsys.readouterr().err
    assert main(["demo", "--out", str(tmp_path), "--participants", "0"]) == 2
    assert "--participants" in capsys.readouterr().err
