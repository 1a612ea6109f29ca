"""One pass over a stored stream gives each window exactly what ``read_stream`` gives,
and refuses (so the caller reads window by window) a stream or windows out of order."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from server.analysis import AnalysisConfig, compute_session, session_context
from server.analysis._compute import _measure_trials
from server.analysis._windows import NotMonotoneError, iter_windows
from server.storage import ColumnSpec, SessionStore, StreamSchema
from tests.analysis._build import SessionBuilder

CFG = AnalysisConfig(workers=1, mi_stride=10)
SCHEMA = StreamSchema("sig", (ColumnSpec("a", "1"), ColumnSpec("b", "1")), fs_hz=1000.0)


def _store(folder: Path, t: np.ndarray, batch: int) -> SessionStore:
    """A session whose stream ``sig`` holds ``t`` (a = t * 2, b = -t) in chunks of ``batch``."""
    store = SessionStore.create(folder, "S1", "P1", streams=[SCHEMA], meta={})
    w = store.writer()
    for i in range(0, t.shape[0], batch):
        sl = slice(i, i + batch)
        w.append_samples("sig", t[sl], {"a": 2.0 * t[sl], "b": -t[sl]})
    w.close()
    return SessionStore.open(folder)


def _same(store: SessionStore, windows: list[tuple[float, float]], batch_rows: int) -> None:
    got = list(iter_windows(store, "sig", windows, ["b", "a"], batch_rows=batch_rows))
    assert len(got) == len(windows)
    for (t0, t1), (t, cols) in zip(windows, got, strict=True):
        t_ref, ref = store.read_stream("sig", t0, t1, columns=["b", "a"])
        assert t.dtype == t_ref.dtype and t.tobytes() == t_ref.tobytes()
        assert list(cols) == list(ref)
        for name in ref:
            assert cols[name].flags.c_contiguous
            assert cols[name].tobytes() == ref[name].tobytes()


def test_windows_equal_read_stream_bit_for_bit(tmp_path: Path) -> None:
    # 1 ms grid with repeated timestamps (a tick written twice) and an irregular gap.
    t = np.round(
        np.concatenate([np.arange(0, 3000) * 1e-3, [2.999, 2.999], 5.0 + np.arange(500) * 1e-3]), 6
    )
    store = _store(tmp_path / "s", t, batch=137)
    windows = [
        (-1.0, -0.5),  # before the stream: empty
        (0.0, 0.010),  # from the first sample, both ends on samples
        (0.005, 0.7),
        (0.5, 1.2),  # overlaps the one before
        (0.6, 0.6),  # one sample
        (1.0, 0.9),  # ends before it starts: empty
        (2.998, 2.999),  # the repeated timestamps
        (3.5, 4.5),  # in the gap: empty
        (4.9, 5.2),
        (5.4, 99.0),  # past the end of the stream
    ]
    for batch_rows in (1, 50, 4096):  # windows across many batches and inside one
        _same(store, windows, batch_rows)
    _same(store, [], 64)


def test_decreasing_timestamps_are_refused(tmp_path: Path) -> None:
    t = np.concatenate([np.arange(0, 100) * 1e-3, np.arange(50, 150) * 1e-3])
    store = _store(tmp_path / "s", t, batch=40)
    # The out-of-order part comes after the only window: refused at the stream's end.
    with pytest.raises(NotMonotoneError, match="timestamps decrease"):
        list(iter_windows(store, "sig", [(0.0, 0.02)], ["a"], batch_rows=16))


def test_windows_out_of_order_are_refused(tmp_path: Path) -> None:
    store = _store(tmp_path / "s", np.arange(0, 100) * 1e-3, batch=40)
    with pytest.raises(NotMonotoneError, match="order of their starts"):
        list(iter_windows(store, "sig", [(0.05, 0.06), (0.01, 0.02)], ["a"]))
    with pytest.raises(NotMonotoneError, match="not finite"):
        list(iter_windows(store, "sig", [(0.01, float("nan"))], ["a"]))


def _rows(rows: list) -> list[str]:
    # repr of floats round-trips exactly (and tells NaN, -0.0 apart): equal reprs, equal bits
    return [repr(r) for r in rows]


def test_session_measures_one_pass_equal_trial_by_trial(tmp_path: Path) -> None:
    b = SessionBuilder(tmp_path / "P1-s1", "P1-s1", "P1", "able")
    b.trial(1, 0, 2, "direct")
    b.trial(1, 1, 0, "near_miss")
    b.trial(2, 0, 1, "timeout")
    b.close()
    ctx = session_context(SessionStore.open(tmp_path / "P1-s1"))
    one, ex1 = _measure_trials(ctx, CFG, one_pass=True)
    each, ex2 = _measure_trials(ctx, CFG, one_pass=False)
    assert len(one) == 3 and _rows(one) == _rows(each) and ex1 == ex2
    assert _rows(compute_session(tmp_path / "P1-s1", CFG).rows) == _rows(each)


def test_a_stream_out_of_order_is_measured_trial_by_trial(tmp_path: Path) -> None:
    b = SessionBuilder(tmp_path / "P1-s1", "P1-s1", "P1", "able")
    first = b.trial(1, 0, 2, "direct")
    b.trial(1, 1, 0, "near_miss")
    # The first trial's last second written again at the end: read_stream finds those
    # samples twice in the first trial's window, a single ordered pass cannot.
    tail = first.t_s >= first.t_s[-1] - 1.0
    b.writer.append_samples("state", first.t_s[tail], {c: v[tail] for c, v in first.cols.items()})
    b.close()
    ctx = session_context(SessionStore.open(tmp_path / "P1-s1"))
    with pytest.raises(NotMonotoneError):
        _measure_trials(ctx, CFG, one_pass=True)
    each, _ = _measure_trials(ctx, CFG, one_pass=False)
    assert each[0].measures.n_samples > first.t_s.shape[0]  # the doubled samples are in
    assert _rows(compute_session(tmp_path / "P1-s1", CFG).rows) == _rows(each)
