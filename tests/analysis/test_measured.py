"""Sessions measured already (on the study's workers) are taken as given, not measured again."""

from __future__ import annotations

from pathlib import Path

from server.analysis import AnalysisConfig, analyze, compute_session, compute_sessions, session_key
from tests.analysis._build import SessionBuilder

CFG = AnalysisConfig(workers=1, mi_stride=10)


def _session(root: Path, code: str) -> Path:
    b = SessionBuilder(root / f"{code}-s1", f"{code}-s1", code, "able")
    b.trial(1, 0, 2, "direct")
    b.trial(4, 0, 1, "near_miss")
    b.close()
    return root / f"{code}-s1"


def test_measured_sessions_are_used_as_given_and_the_others_measured(tmp_path: Path) -> None:
    p1, p2 = _session(tmp_path, "P1"), _session(tmp_path, "P2")
    given = compute_session(p1, CFG)
    seen: list[str] = []
    out = compute_sessions(
        [p1, p2],
        CFG,
        lambda i, n, res: seen.append(res.session_id),
        measured={session_key(p1): given},
    )
    assert out[0] is given  # not measured again
    assert out[1].session_id == "P2-s1" and len(out[1].rows) == 2
    assert sorted(seen) == ["P1-s1", "P2-s1"]  # progress for both
    # The tables from given results equal those of measuring everything here.
    a = analyze([p1, p2], tmp_path / "a", config=CFG, session_reports=False, measured={
        session_key(p1): given, session_key(p2): out[1]})  # fmt: skip
    b = analyze([p1, p2], tmp_path / "b", config=CFG, session_reports=False)
    assert a.trials_csv.read_bytes() == b.trials_csv.read_bytes()
    assert a.summary_csv.read_bytes() == b.summary_csv.read_bytes()
