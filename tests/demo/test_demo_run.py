"""The demo end to end, killed half-way and continued (slow: about a minute).

A subprocess runs the demo with 3 virtual participants (2 able-bodied, 1 amputee-like)
and tiny settings on one worker and is killed with SIGKILL during the second
participant's first block. The sessions it leaves must be valid and analysable; the
same demo run again (two workers) continues the killed session, runs the third
participant and writes the analysis and the report. The third is the amputee-like
VT01, on its own protocol (no ulnar-radial training data, a questionnaire every 2
trials here, so the forms within a block are skipped too).
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from server.analysis import AnalysisConfig, analyze
from server.demo import AMPUTEE_PROTOCOL_FILE, PROTOCOL_FILE, DemoConfig, DemoPaths, run_demo
from server.metrics import MEASURES
from server.protocol import load_protocol
from server.storage import DataRoot
from server.storage.export import export_session
from server.training import load_dataset

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[2]
KILL_AT = "participant 2 of 3 (VA02): block 0 trial 3/4"


def tiny_config(out: Path, workers: int) -> DemoConfig:
    """4 trials per block, 5 s timeout, 3 cue repetitions (the amputee's 2), 10
    evaluations, 10 MLP iterations: every stage runs, nothing learns much. The
    amputee's questionnaire every 2 trials: one within each block, one after it."""
    return DemoConfig(
        out=out,
        participants=2,
        amputee=True,
        trials_per_block=4,
        evaluations=10,
        b_max_iter=10,
        task={"timeout_s": 5.0, "rest_s": 0.5, "rest_max_s": 2.0},
        acquisition={"fe_repetitions": 2, "urd_repetitions": 1, "move_s": 3.0, "hold_s": 0.5},
        amputee_questionnaire_every_n_trials=2,
        workers=workers,
    )


SCRIPT = """
import sys
from server.demo import PROTOCOL_FILE, DemoConfig, DemoPaths, run_demo
run_demo(DemoConfig.model_validate_json(sys.argv[1]), say=lambda s: print(s, flush=True))
"""


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> dict:
    out = tmp_path_factory.mktemp("demo")
    cfg = tiny_config(out, workers=1)
    proc = subprocess.Popen(
        [sys.executable, "-u", "-c", SCRIPT, cfg.model_dump_json()],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    lines = []
    assert proc.stdout is not None
    for line in proc.stdout:
        lines.append(line.rstrip())
        if line.startswith(KILL_AT):
            os.kill(proc.pid, signal.SIGKILL)
            break
    proc.wait(timeout=60)
    killed = proc.returncode == -signal.SIGKILL
    root = DataRoot(out, create=False)
    sessions = {s.participant_code: s.session_id for s in root.list_sessions()}
    # One process: the pool of the analysis (two spawned workers importing the whole
    # server) is exercised by the continued demo's own analysis below.
    interim = analyze(
        [out / sid for sid in sessions.values()],
        out / "interim",
        config=AnalysisConfig(workers=1),
        session_reports=False,
    )
    continued: list[str] = []
    result = run_demo(tiny_config(out, workers=2), say=continued.append)
    events = {o.code: len(root.open_session(o.session_id).events()) for o in result.participants}
    again = run_demo(
        tiny_config(out, workers=1).model_copy(update={"analyze": False}), say=lambda s: None
    )
    events_after = {
        o.code: len(root.open_session(o.session_id).events()) for o in again.participants
    }
    return {
        "events": events,
        "events_after": events_after,
        "again": again,
        "out": out,
        "lines": lines,
        "killed": killed,
        "sessions": sessions,
        "interim": interim,
        "result": result,
        "continued": continued,
    }


def test_killed_demo_leaves_valid_analysable_sessions(demo: dict) -> None:
    assert demo["killed"], "\n".join(demo["lines"][-20:])
    assert set(demo["sessions"]) == {"VA01", "VA02"}  # the third never started
    root = DataRoot(demo["out"], create=False)
    for sid in demo["sessions"].values():
        assert root.open_session(sid).integrity_check() == "ok"
    rows = {r.session_id: r for r in demo["interim"].results}
    first = rows[demo["sessions"]["VA01"]]
    # The first participant finished: 4 blocks x 4 trials, all analysed.
    assert len(first.rows) == 16
    # The second was killed during its first block, right after its third trial: the
    # kill loses what the writer had not committed yet. How many trials that is depends
    # on the loop's speed (the in-silico writer commits every 200 ms of wall time, which
    # is several simulated trials at 200x: docs/storage.md), so the test demands only
    # what holds at any speed: no more than the finished trials, and a prefix of them
    # (the continued demo below runs the rest).
    second = rows[demo["sessions"]["VA02"]]
    assert len(second.rows) <= 3
    stored = [(r.labels.block_index, r.labels.trial_index) for r in second.rows]
    assert stored == [(0, i) for i in range(len(stored))]
    assert demo["interim"].trials_csv.is_file()


def test_progress_lines_name_participant_block_trial_and_eta(demo: dict) -> None:
    text = "\n".join(demo["lines"])
    assert "participant 1 of 3 (VA01): training M" in text
    assert re.search(r"participant 1 of 3 \(VA01\): block 0 trial 1/4 \w+ .*ETA", text)
    assert "participant 1 of 3 (VA01) done: " in text


def test_continued_demo_completes_every_session(demo: dict) -> None:
    res = demo["result"]
    root = DataRoot(demo["out"], create=False)
    by_code = {o.code: o for o in res.participants}
    assert set(by_code) == {"VA01", "VA02", "VT01"}
    assert by_code["VA02"].resumed and by_code["VA02"].session_id == demo["sessions"]["VA02"]
    assert not by_code["VT01"].resumed
    for o in res.participants:
        store = root.open_session(o.session_id)
        assert store.integrity_check() == "ok"
        assert sorted(m.kind for m in store.models()) == ["B", "M"]
        finished = [t for t in store.trials() if t.outcome in ("success", "timeout")]
        assert len(finished) == 16
        assert {b.status for b in store.blocks()} >= {"started", "completed"}
        # The questionnaires were shown and nobody answered.
        assert store.events("questionnaire_shown") and not store.answers()
        skipped = store.events("questionnaire_skipped")
        assert len(skipped) == len(store.events("questionnaire_shown"))
        assert all("no opinions" in e.payload["reason"] for e in skipped)
        # Each session ran its participant's own protocol file ...
        name = AMPUTEE_PROTOCOL_FILE if o.code == "VT01" else PROTOCOL_FILE
        protocol = load_protocol(DemoPaths(demo["out"]).protocols / name)
        assert store.protocol() == protocol.resolved()
        # ... with its questionnaire schedule: 1 form per block, the amputee's 2.
        assert len(skipped) == (8 if o.code == "VT01" else 4)
        # The participant judged "in the target" with its protocol's contact distance.
        screen = protocol.screen
        src = store.sources()[-1].settings
        assert src["settings"]["contact_deg"] == pytest.approx(screen.contact_distance_deg)
        assert math.degrees(src["source"]["contact_rad"]) == pytest.approx(
            screen.contact_distance_deg
        )
    # The amputee's training data has flexion-extension only, the others' both axes.
    axes = {
        code: {t.axis for t in load_dataset(DemoPaths(demo["out"]).datasets / code).trials}
        for code in by_code
    }
    assert axes == {"VA01": {"fe", "urd"}, "VA02": {"fe", "urd"}, "VT01": {"fe"}}
    # The continued session has every trial of every block finished exactly once; a
    # trial the kill cut off (if its start was committed) is marked interrupted.
    va02 = root.open_session(demo["sessions"]["VA02"]).trials()
    done = [(t.block_index, t.trial_index) for t in va02 if t.outcome in ("success", "timeout")]
    assert sorted(done) == sorted({(b, i) for b in (0, 1, 2, 3) for i in range(4)})
    assert {t.outcome for t in va02} <= {"success", "timeout", "interrupted"}


def test_continued_demo_trained_ahead_of_each_session(demo: dict) -> None:
    # On two workers each participant's training is a task ahead of its session: VT01
    # (new) trained there, its session got the stored models and counts them as
    # trained; VA01 and VA02 found theirs in the store (trained by the first run).
    text = "\n".join(demo["continued"])
    assert "participant 3 of 3 (VT01): training M (ahead)" in text
    assert "participant 3 of 3 (VT01): models ready" in text
    assert "participant 3 of 3 (VT01): M: trained ahead for VT01 (training " in text
    assert text.index("(VT01): models ready") < text.index("(VT01): session ")
    by_code = {o.code: o for o in demo["result"].participants}
    assert by_code["VT01"].trainings == {"M": "trained", "B": "trained"}
    root = DataRoot(demo["out"], create=False)
    models = {m.kind: m.parameters for m in root.open_session(by_code["VT01"].session_id).models()}
    assert models["M"]["reused"]["participant"] == "VT01"
    assert models["M"]["reused"]["session_id"] is None  # trained ahead, in no session


def test_continued_demo_writes_analysis_and_report(demo: dict) -> None:
    res = demo["result"]
    a = res.analysis
    assert a is not None and a.report_html.is_file()
    assert sum(len(r.rows) for r in a.results) == 3 * 16
    tests = a.study.tests
    assert len(tests) == 2 * len(MEASURES)
    # The amputee-like participant is reported, not tested.
    assert a.study.untested == ("VT01",)
    assert all(t.result.n_m == 2 and t.result.n_b == 2 for t in tests if t.measure == "tr_s")
    html = a.report_html.read_text()
    # box plots, MI vs TR, at least one chosen trial per method (no questionnaire answers)
    assert not re.search(r"https?://", html) and html.count("data:image/png;base64,") >= 4
    assert "No questionnaire answers" in html
    for o in res.participants:
        assert (Path(o.folder) / "report.html").is_file()


def test_running_a_finished_demo_again_changes_nothing(demo: dict) -> None:
    # Finished sessions are recognised from the store and not reopened by the engine.
    assert demo["events_after"] == demo["events"]
    assert [o.session_id for o in demo["again"].participants] == [
        o.session_id for o in demo["result"].participants
    ]
    assert all(o.trials == 16 for o in demo["again"].participants)


def test_export_works_on_a_demo_session(demo: dict, tmp_path: Path) -> None:
    sid = demo["sessions"]["VA01"]
    files = export_session(demo["out"] / sid, "csv", tmp_path / "export")
    names = {f.name for f in files}
    assert {"trials.csv", "state.csv"} <= names


def _reprs(items: object) -> list[str]:
    # repr of a float round-trips exactly (NaN and -0.0 included): equal reprs, equal bits
    return [repr(x) for x in items]  # type: ignore[attr-defined]


def test_sessions_measured_on_the_workers_equal_the_serial_analysis(
    demo: dict, tmp_path: Path
) -> None:
    res = demo["result"]
    # The continued demo (2 workers) measured every session as a follow-up task of its
    # participant, on a worker, before the study's end ...
    lines = demo["continued"]
    for code in ("VA01", "VA02", "VT01"):
        assert any(s.startswith(f"measures of {code}: session ") for s in lines), lines
    assert lines.index("analysing the sessions ...") > max(
        i for i, s in enumerate(lines) if s.startswith("measures of ")
    )
    # ... and the serial analysis of the same sessions in this process gives the same
    # numbers: every trial's measures, the exclusions, the tables byte for byte.
    serial = analyze(
        [o.folder for o in res.participants],
        tmp_path / "serial",
        config=AnalysisConfig(mi_stride=tiny_config(demo["out"], 1).mi_stride, workers=1),
        session_reports=False,
    )
    a = res.analysis
    assert [r.session_id for r in a.results] == [r.session_id for r in serial.results]
    for on_worker, here in zip(a.results, serial.results, strict=True):
        assert _reprs(on_worker.rows) == _reprs(here.rows)
        assert on_worker.excluded == here.excluded and on_worker.answers == here.answers
    assert a.trials_csv.read_bytes() == serial.trials_csv.read_bytes()
    assert a.summary_csv.read_bytes() == serial.summary_csv.read_bytes()
    assert _reprs(a.study.tests) == _reprs(serial.study.tests)
