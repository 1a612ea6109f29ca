"""Slow end to end: a larger tiny dataset, export, train M (60 evaluations: enough for the
annealer to improve on its start, which is all the test asks of M) and B from the export,
evaluate both from the session folder, figures."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from server.cli import main
from server.storage.export import export_session

from ._synth import write_tiny_dataset

BOUNDS = Path(__file__).resolve().parents[2] / "protocols" / "mtu_bounds.toml"


@pytest.mark.slow
def test_end_to_end_from_an_export(tmp_path: Path, capsys) -> None:
    session = write_tiny_dataset(tmp_path / "s", n_fe=5, n_urd=5, trial_s=3.0, seed=4)
    export = tmp_path / "export"
    export_session(session, "parquet", export)
    m, b = tmp_path / "m.json", tmp_path / "b.json"
    common = ["--dataset", str(export), "--bounds", str(BOUNDS), "--quiet"]
    assert main(["train", *common, "--method", "M", "--evaluations", "60", "--out", str(m)]) == 0
    assert main(["train", *common, "--method", "B", "--out", str(b)]) == 0
    summary = tmp_path / "s.json"
    rc = main(["evaluate", "--model", str(m), "--model", str(b), "--dataset", str(session),
               "--plot", str(tmp_path / "t.png"), "--json", str(summary)])  # fmt: skip
    assert rc == 0
    s = json.loads(summary.read_text())
    mdoc = json.loads(m.read_text())
    # Trained on the export, evaluated on the session: the same data (same hash).
    assert s["dataset"] == mdoc["dataset"]["sha256"]
    trivial = s["trivial"]["validation"]["rmse_rad"]
    b_val = s["models"][str(b)]["validation"]
    # The tiny generator's ch4/ch8 envelopes are proportional to the angle: the MLP
    # alone (q_r) must beat the trivial predictor by half.
    assert b_val["rmse_q_r_rad"] < 0.5 * trivial
    # M: the annealer's best is never worse than its start and improved on it.
    hist = mdoc["history"]
    assert hist["best_cost"] < hist["costs"][0]
    assert s["models"][str(m)]["validation"]["rmse_q_f_rad"] == pytest.approx(
        mdoc["evaluation"]["validation"]["rmse_q_f_rad"], rel=1e-9
    )
    assert (tmp_path / "t.png").stat().st_size > 10_000
