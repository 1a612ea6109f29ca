"""The demo's two protocols (study and amputee), the screen scale and their settings check."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

import server.demo
from server.demo import (
    AMPUTEE_PROTOCOL_FILE,
    DEFAULT_FIELD_PERCENT,
    DEFAULT_PX_PER_DEG,
    PROTOCOL_FILE,
    DemoConfig,
    DemoSettingsError,
    amputee_protocol,
    demo_protocol,
    demo_protocols,
    participant_specs,
)
from server.demo._participant import DemoPaths, participant_protocol
from server.demo._run import prepare_demo
from server.protocol import load_protocol


def _flat(doc: Any, prefix: str = "") -> dict[str, Any]:
    """Leaf path -> value of a nested dict/list (paths like ``blocks[0].name``)."""
    if isinstance(doc, dict):
        out: dict[str, Any] = {}
        for k, v in doc.items():
            out |= _flat(v, f"{prefix}.{k}" if prefix else k)
        return out
    if isinstance(doc, list):
        out = {}
        for i, v in enumerate(doc):
            out |= _flat(v, f"{prefix}[{i}]")
        return out
    return {prefix: doc}


def _differences(a: dict, b: dict) -> set[str]:
    fa, fb = _flat(a), _flat(b)
    return {k for k in fa.keys() | fb.keys() if fa.get(k, "<absent>") != fb.get(k, "<absent>")}


def test_amputee_protocol_differs_from_the_study_only_where_the_paper_did(
    tmp_path: Path,
) -> None:
    cfg = DemoConfig(out=tmp_path, trials_per_block=40)
    study, amputee = demo_protocol(cfg), amputee_protocol(cfg)
    n_blocks = len(study.blocks)
    assert n_blocks == 4 and all(b.questionnaire is not None for b in study.blocks)
    expected = {"name", "description", "acquisition.urd_repetitions"}
    for i in range(n_blocks):
        expected |= {f"blocks[{i}].questionnaire.when", f"blocks[{i}].questionnaire.every_n_trials"}
    assert _differences(study.resolved(), amputee.resolved()) == expected
    assert study.acquisition.urd_repetitions == 15 and amputee.acquisition.urd_repetitions == 0
    assert amputee.acquisition.fe_repetitions == study.acquisition.fe_repetitions
    for s, a in zip(study.blocks, amputee.blocks, strict=True):
        assert s.questionnaire is not None and a.questionnaire is not None
        assert a.questionnaire.ref == s.questionnaire.ref
        assert a.questionnaire.when == "every_n_trials" and a.questionnaire.every_n_trials == 10
        # The paper's amputee: "four times per session" of 40 trials.
        assert a.questionnaire.after_trials(40) == (10, 20, 30, 40)
    assert amputee.name == "demo-study-amputee"


def test_amputee_settings_follow_the_config(tmp_path: Path) -> None:
    cfg = DemoConfig(
        out=tmp_path,
        trials_per_block=8,
        acquisition={"fe_repetitions": 2, "move_s": 3.0},
        amputee_acquisition={"urd_repetitions": 0, "fe_repetitions": 3},
        amputee_questionnaire_every_n_trials=3,
    )
    a = amputee_protocol(cfg)
    # amputee_acquisition is layered over acquisition, which is layered over the base.
    assert (a.acquisition.fe_repetitions, a.acquisition.urd_repetitions) == (3, 0)
    assert a.acquisition.move_s == 3.0
    assert {b.questionnaire.every_n_trials for b in a.blocks if b.questionnaire} == {3}
    assert a.blocks[0].questionnaire.after_trials(8) == (3, 6, 8)
    # An N above the block's trials means "after the block": capped, so it validates.
    big = amputee_protocol(cfg.model_copy(update={"amputee_questionnaire_every_n_trials": 10}))
    assert {b.questionnaire.every_n_trials for b in big.blocks if b.questionnaire} == {8}
    # None keeps the study's schedule; an empty override keeps its acquisition.
    same = cfg.model_copy(
        update={"amputee_questionnaire_every_n_trials": None, "amputee_acquisition": {}}
    )
    assert _differences(demo_protocol(same).resolved(), amputee_protocol(same).resolved()) == {
        "name",
        "description",
    }


def test_bad_amputee_acquisition_is_refused(tmp_path: Path) -> None:
    cfg = DemoConfig(out=tmp_path, amputee_acquisition={"fe_repetitions": 0, "urd_repetitions": 0})
    with pytest.raises(DemoSettingsError, match="amputee protocol"):
        amputee_protocol(cfg)


def test_protocol_files_and_each_participants_own_protocol(tmp_path: Path) -> None:
    cfg = DemoConfig(out=tmp_path, participants=2, trials_per_block=8, px_per_deg=4.0)
    paths = DemoPaths(tmp_path)
    written = prepare_demo(cfg, paths)
    assert list(written) == [PROTOCOL_FILE, AMPUTEE_PROTOCOL_FILE]
    for name, protocol in written.items():
        back = load_protocol(paths.protocols / name)
        assert back == protocol  # read back equal
        assert back.screen.px_per_deg == 4.0
    specs = participant_specs(cfg)
    assert [(s.code, s.protocol_file) for s in specs] == [
        ("VA01", PROTOCOL_FILE), ("VA02", PROTOCOL_FILE), ("VT01", AMPUTEE_PROTOCOL_FILE)
    ]  # fmt: skip
    for s in specs:
        protocol = participant_protocol(s, paths)
        assert protocol == written[s.protocol_file]
        # paper.toml: cursor 8 + target 6 dp at 1 px/dp, here at 4 px/deg: 3.5 deg.
        assert s.source_settings(protocol)["contact_deg"] == pytest.approx(14.0 / 4.0)
    assert participant_protocol(specs[-1], paths).acquisition.urd_repetitions == 0
    assert participant_protocol(specs[0], paths).acquisition.urd_repetitions == 15


def test_default_scale_is_the_demos_and_none_the_base_protocols(tmp_path: Path) -> None:
    protocols = demo_protocols(DemoConfig(out=tmp_path, amputee=False))
    assert list(protocols) == [PROTOCOL_FILE]  # no amputee file without the amputee
    base = load_protocol(DemoConfig(out=tmp_path).base_protocol)
    assert protocols[PROTOCOL_FILE].screen.px_per_deg == DEFAULT_PX_PER_DEG
    assert base.screen.px_per_deg != DEFAULT_PX_PER_DEG
    paper = demo_protocols(DemoConfig(out=tmp_path, amputee=False, px_per_deg=None))
    assert paper[PROTOCOL_FILE].screen == base.screen


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"px_per_deg": 5.0}, "px_per_deg"),
        ({"field_percent": 80.0}, "field_percent"),
        ({"amputee_questionnaire_every_n_trials": None}, "amputee_questionnaire_every_n_trials"),
        ({"amputee_acquisition": {}}, "amputee_acquisition"),
    ],
)
def test_continuing_with_another_scale_or_amputee_setting_is_refused(
    tmp_path: Path, change: dict, field: str
) -> None:
    paths = DemoPaths(tmp_path)
    cfg = DemoConfig(out=tmp_path, trials_per_block=4)
    prepare_demo(cfg, paths)
    before = {p.name: p.read_text() for p in paths.protocols.iterdir()}
    prepare_demo(cfg.model_copy(update={"workers": 1}), paths)  # same settings: continues
    with pytest.raises(DemoSettingsError, match=f"other settings \\({field}\\)"):
        prepare_demo(cfg.model_copy(update=change), paths)
    # Refused before anything was written: the protocols are the first demo's.
    assert {p.name: p.read_text() for p in paths.protocols.iterdir()} == before


@pytest.mark.parametrize("value", ["0", "-2", "nan", "inf"])
def test_cli_rejects_a_bad_px_per_deg(tmp_path: Path, capsys, value: str) -> None:
    from server.cli import main

    assert main(["demo", "--out", str(tmp_path), f"--px-per-deg={value}"]) == 2
    err = capsys.readouterr().err
    assert "--px-per-deg" in err
    assert not (tmp_path / "demo").exists()


def test_cli_passes_px_per_deg_to_the_config(tmp_path: Path, monkeypatch) -> None:
    from server.cli import main

    seen: list[DemoConfig] = []
    monkeypatch.setattr(server.demo, "run_demo", lambda cfg, say: seen.append(cfg))
    assert main(["demo", "--out", str(tmp_path), "--px-per-deg", "7.5"]) == 0
    assert main(["demo", "--out", str(tmp_path)]) == 0
    assert main(["demo", "--out", str(tmp_path), "--paper-settings"]) == 0
    assert [c.px_per_deg for c in seen] == [7.5, DEFAULT_PX_PER_DEG, None]
    assert math.isclose(demo_protocol(seen[0]).screen.px_per_deg, 7.5)
    # The paper's own settings are one flag away: the base protocol's scale, and the
    # other defaults are the paper's budgets already.
    assert demo_protocol(seen[2]).screen == load_protocol(seen[2].base_protocol).screen
    assert seen[1].evaluations == 5000 and seen[1].trials_per_block == 40
    # Both at once: refused, before anything runs.
    assert main(["demo", "--out", str(tmp_path), "--paper-settings", "--px-per-deg", "2"]) == 2
    assert len(seen) == 3


def _field_percents(protocol) -> dict[str, float | None]:
    return {
        b.name: None if b.force_field is None else b.force_field.magnitude_percent
        for b in protocol.blocks
    }


def test_default_field_is_the_demos_and_none_the_base_protocols(tmp_path: Path) -> None:
    base = load_protocol(DemoConfig(out=tmp_path).base_protocol)
    base_fields = {n: p for n, p in _field_percents(base).items() if p is not None}
    assert set(base_fields.values()) == {80.0}  # paper.toml: the paper's 80 %
    study = demo_protocol(DemoConfig(out=tmp_path))
    fields = _field_percents(study)
    assert {n: p for n, p in fields.items() if p is not None} == {
        n: DEFAULT_FIELD_PERCENT for n in base_fields
    }  # every force-field block of the study, and only those
    assert sum(p is None for p in fields.values()) == 2  # the free-space blocks keep none
    paper = demo_protocol(DemoConfig(out=tmp_path, field_percent=None))
    assert set(p for p in _field_percents(paper).values() if p is not None) == {80.0}
    # A sweep's dotted key is applied last, over the demo's default.
    swept = demo_protocol(
        DemoConfig(out=tmp_path, overrides={"blocks.*.force_field.magnitude_percent": 20.0})
    )
    assert set(p for p in _field_percents(swept).values() if p is not None) == {20.0}


def test_identity_without_field_percent_is_the_base_protocols_field(tmp_path: Path) -> None:
    # A demo written before the setting ran the base protocol's field: its identity
    # (no key) must still match a config that asks for the base protocol's field.
    assert "field_percent" not in DemoConfig(out=tmp_path, field_percent=None).identity()
    assert DemoConfig(out=tmp_path).identity()["field_percent"] == DEFAULT_FIELD_PERCENT
    # ... and so must the base protocol's value given as a number (paper.toml: 80 %),
    # which is how the CLI continues such a demo at another scale.
    at_80 = DemoConfig(out=tmp_path, field_percent=80.0).identity()
    assert at_80 == DemoConfig(out=tmp_path, field_percent=None).identity()
    assert DemoConfig(out=tmp_path, field_percent=79.0).identity()["field_percent"] == 79.0


@pytest.mark.parametrize("value", ["-1", "nan", "inf"])
def test_cli_rejects_a_bad_field_percent(tmp_path: Path, capsys, value: str) -> None:
    from server.cli import main

    assert main(["demo", "--out", str(tmp_path), f"--field-percent={value}"]) == 2
    assert "--field-percent" in capsys.readouterr().err
    assert not (tmp_path / "demo").exists()


def test_cli_field_percent_and_paper_settings(tmp_path: Path, monkeypatch, capsys) -> None:
    from server.cli import main

    seen: list[DemoConfig] = []
    monkeypatch.setattr(server.demo, "run_demo", lambda cfg, say: seen.append(cfg))
    assert main(["demo", "--out", str(tmp_path), "--field-percent", "12.5"]) == 0
    assert main(["demo", "--out", str(tmp_path)]) == 0
    assert main(["demo", "--out", str(tmp_path), "--paper-settings"]) == 0
    assert [c.field_percent for c in seen] == [12.5, DEFAULT_FIELD_PERCENT, None]
    assert [c.px_per_deg for c in seen] == [DEFAULT_PX_PER_DEG] * 2 + [None]
    for flag in (["--px-per-deg", "3"], ["--field-percent", "5"]):
        assert main(["demo", "--out", str(tmp_path), "--paper-settings", *flag]) == 2
        err = capsys.readouterr().err
        assert "--paper-settings" in err and flag[0] in err
    assert len(seen) == 3  # the refused runs never started
