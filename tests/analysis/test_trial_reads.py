"""Each trial's samples are its window of the stored stream, whatever the stream's order.

The analysis reads one window per trial through ``read_stream`` (tests/storage checks
that a range read is the full read cut to the range); these check what the measures
see: exactly the window's samples, also when part of the stream was written twice.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from server.analysis import AnalysisConfig, compute_session, session_context, trial_data
from server.analysis._compute import _measure_trials
from server.analysis._load import read_trial_columns
from server.storage import SessionStore
from tests.analysis._build import SessionBuilder

CFG = AnalysisConfig(workers=1, mi_stride=10)


def _rows(rows: list) -> list[str]:
    # repr of floats round-trips exactly (and tells NaN, -0.0 apart): equal reprs, equal bits
    return [repr(r) for r in rows]


def test_each_trial_reads_its_window_of_the_stream(tmp_path: Path) -> None:
    b = SessionBuilder(tmp_path / "P1-s1", "P1-s1", "P1", "able")
    b.trial(1, 0, 2, "direct")
    b.trial(1, 1, 0, "near_miss")
    b.trial(2, 0, 1, "timeout")
    b.close()
    store = SessionStore.open(tmp_path / "P1-s1")
    ctx = session_context(store)
    t_all, cols_all = store.read_stream("state")
    for labels in ctx.trials:
        data = trial_data(ctx, labels)
        inside = (t_all >= labels.onset_t_s) & (t_all <= labels.end_t_s)
        assert data.t_s.tobytes() == t_all[inside].tobytes()
        assert data.q_f_rad.tobytes() == cols_all["q_f_rad"][inside].tobytes()
    rows, _ = _measure_trials(ctx, CFG)
    assert len(rows) == 3
    assert _rows(compute_session(tmp_path / "P1-s1", CFG).rows) == _rows(rows)


def test_a_trial_whose_samples_were_written_twice_is_excluded_not_misread(
    tmp_path: Path,
) -> None:
    b = SessionBuilder(tmp_path / "P1-s1", "P1-s1", "P1", "able")
    first = b.trial(1, 0, 2, "direct")
    second = b.trial(1, 1, 0, "near_miss")
    # The first trial's last second written again at the end: its window holds those
    # samples twice, in commit order, so its times are not increasing.
    tail = first.t_s >= first.t_s[-1] - 1.0
    b.writer.append_samples("state", first.t_s[tail], {c: v[tail] for c, v in first.cols.items()})
    b.close()
    ctx = session_context(SessionStore.open(tmp_path / "P1-s1"))
    lab = ctx.trials[0]
    t, _ = read_trial_columns(ctx.store, lab, ["q_f_rad"])
    inside = (first.t_s >= lab.onset_t_s) & (first.t_s <= lab.end_t_s)
    assert t.shape[0] == int(np.count_nonzero(inside)) + int(np.count_nonzero(tail))
    rows, excluded = _measure_trials(ctx, CFG)
    assert [(r.labels.block_index, r.labels.trial_index) for r in rows] == [(1, 1)]
    assert rows[0].measures.n_samples == second.t_s.shape[0]
    assert [(e.trial_index, "strictly increasing" in e.reason) for e in excluded] == [(0, True)]
    result = compute_session(tmp_path / "P1-s1", CFG)
    assert _rows(result.rows) == _rows(rows) and list(result.excluded) == excluded
