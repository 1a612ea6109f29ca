"""``impedance-lab train`` / ``evaluate`` end to end on the tiny dataset, and bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from server.cli import main

from ._synth import write_tiny_dataset

BOUNDS = Path(__file__).resolve().parents[2] / "protocols" / "mtu_bounds.toml"


def test_train_and_evaluate_end_to_end(tiny_dataset: Path, tmp_path: Path, capsys) -> None:
    m, mr, b = tmp_path / "m.json", tmp_path / "mr.json", tmp_path / "b.json"
    base = ["train", "--dataset", str(tiny_dataset), "--bounds", str(BOUNDS)]
    assert main([*base, "--method", "M", "--evaluations", "40", "--out", str(m)]) == 0
    err = capsys.readouterr().err
    assert "40/40" in err and "ETA" in err  # the progress bar on stderr
    assert (
        main(
            [
                *base,
                "--method",
                "M",
                "--signal",
                "q_r",
                "--evaluations",
                "30",
                "--seed",
                "3",
                "--out",
                str(mr),
                "--quiet",
            ]
        )
        == 0
    )
    assert main([*base, "--method", "B", "--lags", "2", "--out", str(b)]) == 0
    out = capsys.readouterr().out
    assert "trivial" in out and "model:" in out
    doc = json.loads(mr.read_text())
    assert doc["signal"] == "q_r" and doc["seed"] == 3 and doc["optimiser"]["evaluations"] == 30
    plot, ctl, summ = tmp_path / "t.png", tmp_path / "c.png", tmp_path / "s.json"
    assert (
        main(
            [
                "evaluate",
                "--model",
                str(m),
                "--model",
                str(mr),
                "--model",
                str(b),
                "--dataset",
                str(tiny_dataset),
                "--plot",
                str(plot),
                "--plot-controller",
                str(ctl),
                "--json",
                str(summ),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "trivial (training-mean angle)" in out
    for png in (plot, ctl):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    s = json.loads(summ.read_text())
    assert len(s["models"]) == 3
    mv = s["models"][str(m)]
    assert mv["validation"]["rmse_q_f_rad"] == pytest.approx(
        json.loads(m.read_text())["evaluation"]["validation"]["rmse_q_f_rad"], rel=1e-9
    )  # the kernel's cost and the per-trial evaluation agree


def test_missing_channels_fail_with_a_clear_message(tmp_path: Path, capsys) -> None:
    folder = write_tiny_dataset(tmp_path / "ch", channels=[f"ch{i}" for i in range(1, 8)])
    rc = main(
        ["train", "--dataset", str(folder), "--method", "B", "--out", str(tmp_path / "b.json")]
    )
    assert rc == 2
    assert "missing channel(s) ch8" in capsys.readouterr().err
    assert not (tmp_path / "b.json").exists()


def test_empty_trial_fails(tmp_path: Path, capsys) -> None:
    folder = write_tiny_dataset(tmp_path / "e", empty_trial=1)
    rc = main(
        ["train", "--dataset", str(folder), "--method", "M", "--out", str(tmp_path / "m.json")]
    )
    assert rc == 2 and "empty trial" in capsys.readouterr().err


def test_bad_bounds_fail_before_the_dataset_is_read(tmp_path: Path, capsys, monkeypatch) -> None:
    bad = tmp_path / "bounds.toml"
    bad.write_text(BOUNDS.read_text().replace("lower = 1000.0", "lower = 99000.0"))

    def boom(*a, **k):
        raise AssertionError("dataset read before the bounds were validated")

    monkeypatch.setattr("server.training.load_dataset", boom)
    rc = main(
        [
            "train",
            "--dataset",
            str(tmp_path),
            "--method",
            "M",
            "--bounds",
            str(bad),
            "--out",
            str(tmp_path / "m.json"),
        ]
    )
    assert rc == 2
    err = capsys.readouterr().err
    assert "F_max" in err and "lower" in err


def test_evaluate_rejects_a_bad_model_file(tiny_dataset: Path, tmp_path: Path, capsys) -> None:
    f = tmp_path / "x.json"
    f.write_text("{not json")
    assert main(["evaluate", "--model", str(f), "--dataset", str(tiny_dataset)]) == 2
    assert "not a JSON model file" in capsys.readouterr().err


def test_train_start_options_and_writing_a_start_file(
    tiny_dataset: Path, tmp_path: Path, capsys
) -> None:
    """--out-start writes the trained parameters as a start file; --start takes it (or a
    model file, 'default', 'random'); a missing start file is refused before training."""
    base = ["train", "--dataset", str(tiny_dataset), "--bounds", str(BOUNDS), "--method", "M",
            "--evaluations", "8", "--quiet"]  # fmt: skip
    m1, s1 = tmp_path / "m1.json", tmp_path / "s1.toml"
    assert main([*base, "--start", "default", "--out", str(m1), "--out-start", str(s1)]) == 0
    assert "start file:" in capsys.readouterr().out
    doc1 = json.loads(m1.read_text())
    assert doc1["optimiser"]["start"]["kind"] == "default"
    m2 = tmp_path / "m2.json"
    assert main([*base, "--start", str(s1), "--out", str(m2)]) == 0
    doc2 = json.loads(m2.read_text())
    st = doc2["optimiser"]["start"]
    assert st["kind"] == "file" and st["dataset_sha256"] == doc1["dataset"]["sha256"]
    assert st["extensor"] == {k: doc1["config"]["extensor"][k] for k in st["extensor"]}
    # it starts where the first training ended: its first evaluation is that best cost
    assert doc2["history"]["costs"][0] == pytest.approx(doc1["history"]["best_cost"], rel=1e-12)
    m3 = tmp_path / "m3.json"
    assert main([*base, "--start", str(m1), "--out", str(m3)]) == 0  # a model file
    assert json.loads(m3.read_text())["history"]["costs"][0] == doc2["history"]["costs"][0]
    assert main([*base, "--start", "random", "--out", str(tmp_path / "r.json")]) == 0
    assert json.loads((tmp_path / "r.json").read_text())["optimiser"]["start"]["kind"] == "random"
    capsys.readouterr()
    assert main([*base, "--start", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "x")]) == 2
    assert "--start: no such file" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_train_uses_the_protocols_training_step_unless_told(
    tiny_dataset: Path, tmp_path: Path, capsys
) -> None:
    """``train`` trains at protocols/paper.toml's [training.m] step_ms, as a session of the
    shipped protocol does (issue 16), and ``--step-ms`` chooses another; a step that does not
    divide the 40 ms feature row is refused by name before anything runs."""
    from server.protocol import load_protocol

    shipped = load_protocol(BOUNDS.with_name("paper.toml")).training.m.step_ms
    base = ["train", "--dataset", str(tiny_dataset), "--bounds", str(BOUNDS), "--method", "M"]
    steps = {}
    for extra, name in (([], "default"), (["--step-ms", "1"], "one")):
        out = tmp_path / f"{name}.json"
        assert main([*base, "--evaluations", "4", "--quiet", "--out", str(out), *extra]) == 0
        steps[name] = json.loads(out.read_text())["optimiser"]["training_step"]["step_ms"]
    assert steps == {"default": shipped, "one": 1.0}
    assert shipped != 1.0  # else the default would not be told apart from the paper's step
    capsys.readouterr()
    bad = [*base, "--evaluations", "4", "--quiet", "--out", str(tmp_path / "x.json")]
    assert main([*bad, "--step-ms", "3"]) != 0
    assert "step_ms" in capsys.readouterr().err
    assert not (tmp_path / "x.json").exists()
