"""LiveSession's hand-off to storage: one writer call per flush carries every stream's
rows, exactly as buffered; a block the writer refuses costs only its own stream (a
fault), and a full queue is a fault, never an exception in the loop."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from server.runtime._faults import FaultLog
from server.runtime._session import LiveSession
from server.runtime._streams import session_streams
from server.storage import DataRoot, SessionStore, SessionWriter


def _session(
    tmp_path: Path, flush_s: float = 0.04, **writer: Any
) -> tuple[LiveSession, SessionStore, list[Any]]:
    root = DataRoot(tmp_path / "sessions")
    root.add_participant("P01")
    store = root.create_session("s01", "P01", streams=session_streams(8, 200.0))
    faults: list[Any] = []
    s = LiveSession(
        store,
        store.writer(**writer),
        SimpleNamespace(name="test"),  # type: ignore[arg-type]
        SimpleNamespace(),  # type: ignore[arg-type]
        clock_t0_s=10.0,
        t_offset_s=2.0,
        publish=lambda topic, payload: None,
        faults=FaultLog(report=faults.append, min_interval_s=0.0),
        n_channels=8,
        flush_s=flush_s,
    )
    return s, store, faults


def _fill(s: LiveSession, k: int, emg: np.ndarray, features: bool = True) -> None:
    """Tick ``k`` (16 ms): 16 state rows as a block, 3 EMG samples, one feature row."""
    t_blk, rows = s.state_rows.reserve(16)
    rows[:] = np.arange(16 * 20).reshape(16, 20) + 1000.0 * k
    t_blk[:] = (16 * k + np.arange(1, 17)) * 1e-3
    s.store_raw(10.0 + k * 0.016 + np.arange(3) * 0.005, emg)
    if features:
        s.store_features(np.array([10.0 + k * 0.016]), emg[:1] * 2.0, emg[:1] * 0.5)
    s.state_rows.commit(16)


def test_each_flush_is_one_writer_call_with_every_stream(tmp_path: Path) -> None:
    s, store, faults = _session(tmp_path)
    calls: list[list[str]] = []
    real = s.writer.append_rows

    def spy(batches: Any) -> bool:
        calls.append([b[0] for b in batches])
        return real(batches)

    s.writer.append_rows = spy  # type: ignore[method-assign]
    rng = np.random.default_rng(0)
    emgs = [rng.integers(-128, 128, (3, 8)).astype(float) for _ in range(40)]
    for k in range(40):
        _fill(s, k, emgs[k])
        if k < 21:  # a hand-off every 40 ms: at ticks 0, 3, ... 18 (48 rows each) ...
            s.maybe_flush(k * 0.016)
    s.flush_rows()  # ... then 21 ticks at once: the 256-row buffer filled in between
    s.writer.close()
    every = ["state", "emg", "rms", "features"]
    assert calls == [every] * 7 + [["state", "state", "emg", "rms", "features"]]
    assert faults == []
    t, cols = store.read_stream("state")
    np.testing.assert_array_equal(t, np.arange(1, 641) * 1e-3)
    expect = np.concatenate([np.arange(320).reshape(16, 20) + 1000.0 * k for k in range(40)])
    np.testing.assert_array_equal(cols["q_r_rad"], expect[:, 0])
    np.testing.assert_array_equal(cols["tick_compute_s"], expect[:, 19])
    t_emg, emg = store.read_stream("emg")
    t_loop = np.concatenate([10.0 + k * 0.016 + np.arange(3) * 0.005 for k in range(40)])
    np.testing.assert_array_equal(t_emg, t_loop - 10.0 + 2.0)  # session time, as stored
    np.testing.assert_array_equal(emg["emg_5"], np.concatenate([e[:, 5] for e in emgs]))
    _, rms = store.read_stream("rms")
    _, feat = store.read_stream("features")
    np.testing.assert_array_equal(rms["rms_2"], [e[0, 2] * 2.0 for e in emgs])
    np.testing.assert_array_equal(feat["rms_7"], [e[0, 7] * 0.5 for e in emgs])
    assert s.samples_written == {"state": 640, "emg": 120, "rms": 40, "features": 40}


def test_a_refused_block_costs_only_its_stream(tmp_path: Path) -> None:
    s, store, faults = _session(tmp_path)
    _fill(s, 0, np.ones((3, 8)), features=False)
    s.store_features(np.array([10.05]), np.ones((1, 7)), None)  # a feature row short of a channel
    s.flush_rows()
    _fill(s, 1, np.ones((3, 8)))
    s.store_raw(np.array([10.05]), np.ones((1, 7)))  # EMG parts that do not fit together
    s.flush_rows()
    s.writer.close()
    assert [f["fault"] for f in faults] == ["storage", "storage"]
    assert "'rms': rows must be float64 of shape (1, 8)" in faults[0]["message"]
    assert faults[1]["message"].startswith("emg: ")
    assert (store.stream_rows("rms"), store.stream_rows("emg")) == (1, 3)  # the others' rows
    assert (store.stream_rows("state"), store.stream_rows("features")) == (32, 1)


def test_a_full_queue_is_a_fault_and_the_next_flush_goes_on(tmp_path: Path) -> None:
    s, store, faults = _session(tmp_path, queue_batches=1, start=False)
    writer: SessionWriter = s.writer
    for k in range(3):
        _fill(s, k, np.ones((3, 8)))
        s.flush_rows()
    assert [f["fault"] for f in faults] == ["storage_queue_full"] * 2
    assert "state, emg, rms, features batch dropped" in faults[0]["message"]
    writer.start()
    writer.close()
    assert store.stream_rows("state") == 16  # the first hand-off, the one queued


def test_a_longer_flush_period_hands_off_less_often_and_stores_the_same(tmp_path: Path) -> None:
    # The headless engine's 0.5 s period (demo/_engine.py): fewer writer calls, the
    # same rows stored (the 256-row buffer's full blocks wait for the next hand-off).
    stored = {}
    for flush_s in (0.04, 0.5):
        s, store, faults = _session(tmp_path / f"f{flush_s}", flush_s=flush_s)
        n_calls = [0]
        real = s.writer.append_rows

        def spy(batches: Any, real: Any = real, n_calls: list[int] = n_calls) -> bool:
            n_calls[0] += 1
            return real(batches)

        s.writer.append_rows = spy  # type: ignore[method-assign]
        rng = np.random.default_rng(1)
        for k in range(100):  # 1.6 s of session time
            _fill(s, k, rng.integers(-128, 128, (3, 8)).astype(float))
            s.maybe_flush(k * 0.016)
        s.flush_rows()
        s.writer.close()
        assert faults == []
        stored[flush_s] = (n_calls[0], store.read_stream("state"), store.read_stream("emg"))
    # 16 ms ticks: 40 ms -> ticks 0, 3, ..., 99 (nothing left for the last call);
    # 0.5 s -> ticks 0, 32, 64, 96, then the last call's 3 ticks.
    assert (stored[0.04][0], stored[0.5][0]) == (34, 5)
    for i in (1, 2):
        t_a, cols_a = stored[0.04][i]
        t_b, cols_b = stored[0.5][i]
        np.testing.assert_array_equal(t_a, t_b)
        assert cols_a.keys() == cols_b.keys()
        for name in cols_a:
            np.testing.assert_array_equal(cols_a[name], cols_b[name])


def test_flush_period_must_be_positive(tmp_path: Path) -> None:
    import pytest

    from server.runtime._config import EngineConfig

    with pytest.raises(ValueError, match="flush_s"):
        _session(tmp_path, flush_s=0.0)
    with pytest.raises(ValueError, match="flush_s"):
        EngineConfig(flush_s=-1.0)
