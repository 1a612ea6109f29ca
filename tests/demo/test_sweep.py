"""``impedance-lab sweep`` on a tiny grid: 2 screen scales x 1 seed x 1 participant, on a
2-worker embedded Dask cluster (each session one task), tiny trials; then the same
sweep again (nothing is rerun) and another grid in the same folder (refused).
Unknown keys and bad values are refused by name before anything runs."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from server.cli import main
from server.demo import DEMO_KEYS, DemoConfig, DemoSettingsError, Sweep, run_sweep, validate_sweep
from server.protocol import load_protocol
from server.storage import DataRoot

# A hang guard: the fixture runs two tiny sweeps (about 2 min at load 20 here).
pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]


def tiny_base(out: Path, workers: int = 2) -> DemoConfig:
    """4 trials per block, 2 s timeout and 0.5 s dwell, 2 + 1 cue repetitions, 0.5 s calibration
    contractions and rests (set by dotted keys, as a sweep would), 10 evaluations of
    M, 10 MLP iterations: every stage runs, nothing learns much."""
    return DemoConfig(
        out=out,
        participants=1,
        amputee=False,
        trials_per_block=4,
        evaluations=10,
        b_max_iter=10,
        task={"timeout_s": 2.0, "dwell_s": 0.5, "rest_s": 0.3, "rest_max_s": 1.0},
        acquisition={"fe_repetitions": 2, "urd_repetitions": 1, "move_s": 3.0, "hold_s": 0.5},
        overrides={"calibration.contraction_s": 0.5, "calibration.rest_s": 0.5},
        workers=workers,
    )


GRID = {"screen.px_per_deg": (2.0, 10.0)}


@pytest.fixture(scope="module")
def swept(tmp_path_factory: pytest.TempPathFactory) -> dict:
    out = tmp_path_factory.mktemp("sweep")
    lines: list[str] = []
    first = run_sweep(Sweep(GRID, (0,), tiny_base(out)), say=lines.append, point_reports=False)
    events = {
        p.point.name: len(DataRoot(Path(p.sessions[0].folder).parent).open_session(
            p.sessions[0].session_id).events())
        for p in first.points
    }  # fmt: skip
    # Again, in this process (one worker: no cluster to start): nothing runs again.
    again = run_sweep(
        Sweep(GRID, (0,), tiny_base(out, workers=1)), say=lambda s: None, point_reports=False
    )
    events_after = {
        p.point.name: len(DataRoot(Path(p.sessions[0].folder).parent).open_session(
            p.sessions[0].session_id).events())
        for p in again.points
    }  # fmt: skip
    return {"out": out, "first": first, "again": again, "lines": lines,
            "events": events, "events_after": events_after}  # fmt: skip


def test_each_point_runs_its_own_protocol_and_sessions(swept: dict) -> None:
    first = swept["first"]
    assert [p.point.values for p in first.points] == [
        {"screen.px_per_deg": 2.0},
        {"screen.px_per_deg": 10.0},
    ]
    for res, scale in zip(first.points, (2.0, 10.0), strict=True):
        (session,) = res.sessions
        folder = Path(session.folder)
        store = DataRoot(folder.parent).open_session(session.session_id)
        assert store.protocol()["screen"]["px_per_deg"] == scale
        proto = load_protocol(folder.parent / "demo" / "protocols" / "demo-study.toml")
        assert proto.screen.px_per_deg == scale
        # The virtual participant judged "in the target" by that point's screen.
        src = store.sources()[-1].settings["settings"]
        assert src["contact_deg"] == pytest.approx(proto.screen.contact_distance_deg)
        assert session.trials == 16


def test_table_has_every_measure_and_test_per_point_and_condition(swept: dict) -> None:
    with swept["first"].table_csv.open() as f:
        rows = list(csv.DictReader(f))
    assert [(r["point"], r["screen.px_per_deg"], r["condition"]) for r in rows] == [
        ("p01", "2.0", "free"), ("p01", "2.0", "field"),
        ("p02", "10.0", "free"), ("p02", "10.0", "field"),
    ]  # fmt: skip
    for r in rows:
        assert r["n_tested"] == "1"
        for m in ("sr_pct", "tr_s", "nm", "pe_pct", "sparc", "mi_tauf_qr_nat"):
            for col in (f"{m}_M", f"{m}_B", f"{m}_p", f"{m}_r", f"{m}_test"):
                assert col in r
        assert 0.0 <= float(r["sr_pct_M"]) <= 100.0 and 0.0 <= float(r["sr_pct_B"]) <= 100.0
        # One participant per method: the exact one-tailed test's smallest p is 1/2.
        p = float(r["tr_s_p"])
        assert math.isnan(p) or 0.5 <= p <= 1.0
    # The SR in the table is the participant's share of successes in its trials.
    study = swept["first"].points[0].study
    sr = {
        (s.method, s.condition): 100.0 * s.n_success / s.n_trials
        for s in study.summary
        if s.participant == "VA01"
    }
    assert float(rows[0]["sr_pct_M"]) == pytest.approx(sr[("M", "free")])
    assert float(rows[1]["sr_pct_B"]) == pytest.approx(sr[("B", "field")])


def test_figure_and_report_are_written(swept: dict) -> None:
    first = swept["first"]
    assert first.figure_png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    html = first.report_html.read_text()
    assert "screen.px_per_deg" in html and html.count("data:image/png;base64,") == 1
    assert "<script" not in html and "http" not in html
    text = "\n".join(swept["lines"])
    assert "sweep: 2 point(s) x 1 seed(s) x 1 participant(s) = 2 sessions, 2 worker(s)" in text
    assert "participant 1 of 2 (p01-s0/VA01): training M" in text
    assert "participant 2 of 2 (p02-s0/VA01) done:" in text


def test_points_that_vary_no_training_input_share_one_training_per_method(swept: dict) -> None:
    """The two points differ only in the screen scale, which the training does not read:
    each method is trained by one session (the other waits for it, or finds it stored)
    and handed to the other, which stores it as its model, marked with where it came from."""
    sessions = [p.sessions[0] for p in swept["first"].points]
    # By folder: two points' sessions of one participant that start in the same second
    # have the same session id (in different point folders).
    models = {}
    for o in sessions:
        store = DataRoot(Path(o.folder).parent).open_session(o.session_id)
        models[o.folder] = {m.kind: m for m in store.models()}
    for method in ("M", "B"):
        sources = [o.trainings[method] for o in sessions]
        assert sorted(sources) == ["reused", "trained"]
        trained, reused = (
            models[o.folder][method]
            for o in sorted(sessions, key=lambda o: o.trainings[method] != "trained")
        )
        rec = reused.parameters["reused"]
        assert reused.info["progress"]["reused"] == rec
        by = next(o for o in sessions if o.trainings[method] == "trained")
        assert rec["session_id"] == by.session_id and rec["participant"] == "VA01"
        assert (swept["out"] / rec["file"]).is_file()
        # The model itself is the trained one's; only its dataset's folder is this session's.
        a = {k: v for k, v in trained.parameters.items() if k not in ("wall_time_s", "dataset")}
        b = {
            k: v
            for k, v in reused.parameters.items()
            if k not in ("wall_time_s", "dataset", "reused")
        }
        assert a == b
        da, db = trained.parameters["dataset"], reused.parameters["dataset"]
        assert {**da, "path": None} == {**db, "path": None} and da["path"] != db["path"]
    assert "trainings: 2 trained, 2 reused" in "\n".join(swept["lines"])


def test_the_same_sweep_again_reruns_nothing(swept: dict) -> None:
    assert swept["events_after"] == swept["events"]
    assert [o.session_id for p in swept["again"].points for o in p.sessions] == [
        o.session_id for p in swept["first"].points for o in p.sessions
    ]


def test_another_grid_in_the_same_folder_is_refused(swept: dict) -> None:
    other = Sweep({"screen.px_per_deg": (2.0, 5.0)}, (0,), tiny_base(swept["out"]))
    with pytest.raises(DemoSettingsError, match="holds a sweep with other settings"):
        run_sweep(other, say=lambda s: None)


@pytest.mark.parametrize(
    ("key", "values", "message"),
    [
        ("screen.px_per_dg", (2.0,), "unknown protocol key 'screen.px_per_dg': screen has no"),
        ("trials", (8,), "unknown protocol key 'trials': the protocol has no 'trials'"),
        ("blocks.*.force_field.scale", (50.0,), "force_field has no 'scale'"),
        ("screen.px_per_deg", (-1.0,), "p01 (screen.px_per_deg = -1.0)"),
        ("trials_per_block", (4, 6), "p02 (trials_per_block = 6)"),
    ],
)
def test_unknown_keys_and_bad_values_are_refused_before_anything_runs(
    tmp_path: Path, key: str, values: tuple, message: str
) -> None:
    with pytest.raises(DemoSettingsError) as info:
        validate_sweep(Sweep({key: values}, (0,), tiny_base(tmp_path / "s")))
    assert message in str(info.value)
    assert not (tmp_path / "s").exists()


def test_the_four_named_settings_are_sweepable(tmp_path: Path) -> None:
    grid = {
        "screen.px_per_deg": (2.0, 5.0),
        "blocks.*.force_field.magnitude_percent": (40.0, 80.0),
        "trials_per_block": (4, 8),
        "evaluations": (10, 20),
    }
    runs = validate_sweep(Sweep(grid, (0, 1), tiny_base(tmp_path)))
    assert len(runs) == 16 * 2
    point, seed, cfg = runs[-1]
    assert point.values == {k: v[-1] for k, v in grid.items()} and seed == 1
    assert (cfg.trials_per_block, cfg.evaluations) == (8, 20)
    assert "evaluations" in DEMO_KEYS and "trials_per_block" in DEMO_KEYS
    assert cfg.overrides == {
        "calibration.contraction_s": 0.5,  # the base's, kept at every point
        "calibration.rest_s": 0.5,
        "screen.px_per_deg": 5.0,
        "blocks.*.force_field.magnitude_percent": 80.0,
    }


def test_cli_refuses_an_unknown_key_by_name(tmp_path: Path, capsys) -> None:
    rc = main(["sweep", "--set", "screen.pxperdeg=2,5", "--out", str(tmp_path / "s")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "unknown protocol key 'screen.pxperdeg'" in err and "px_per_deg" in err


def test_settings_parse_as_json_values_or_bare_strings() -> None:
    from server.demo import parse_setting

    assert parse_setting("screen.px_per_deg=2, 5.5") == ("screen.px_per_deg", (2, 5.5))
    assert parse_setting("strategy=keeps_low,true") == ("strategy", ("keeps_low", True))
    with pytest.raises(DemoSettingsError, match="KEY=V1,V2"):
        parse_setting("screen.px_per_deg")
