"""LiveSession keeps the loop times of buffered samples and makes them session times
once per hand-off: the stored times must be the very numbers the per-call conversion
(``t_loop - clock_t0_s + t_offset_s`` at each ``store_*`` call, the code before
that change, kept here as the reference) gives, for one part or many."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from server.runtime._faults import FaultLog
from server.runtime._session import LiveSession


class _Writer:
    def __init__(self) -> None:
        self.calls: list[list[Any]] = []

    def append_rows(self, batches: list[Any]) -> bool:
        self.calls.append(batches)
        return True


def _session(t0_s: float, offset_s: float) -> tuple[LiveSession, _Writer]:
    w = _Writer()
    s = LiveSession(
        SimpleNamespace(session_id="s", participant_code="P"),  # type: ignore[arg-type]
        w,  # type: ignore[arg-type]
        SimpleNamespace(name="test"),  # type: ignore[arg-type]
        SimpleNamespace(),  # type: ignore[arg-type]
        clock_t0_s=t0_s,
        t_offset_s=offset_s,
        publish=lambda topic, payload: None,
        faults=FaultLog(report=lambda f: None, min_interval_s=0.0),
        n_channels=8,
    )
    return s, w


@pytest.mark.parametrize("n_parts", [1, 2, 31])
def test_times_at_hand_off_equal_the_per_call_conversion(n_parts: int) -> None:
    rng = np.random.default_rng(n_parts)
    # odd clock origins: the subtraction and addition round differently per value
    t0_s, offset_s = 12345.678901234567, 0.1 + 0.2
    s, w = _session(t0_s, offset_s)
    ref: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {"emg": [], "rms": [], "features": []}
    for _ in range(n_parts):
        t_emg = t0_s + rng.uniform(0.0, 1e4) + np.arange(rng.integers(1, 5)) * 0.005
        emg = rng.integers(-128, 128, (t_emg.shape[0], 8)).astype(np.float64)
        s.store_raw(t_emg, emg)
        ref["emg"].append((t_emg - t0_s + offset_s, emg))
        t_row = t_emg[-1:] + rng.uniform(size=1)
        raw, norm = rng.uniform(0, 50, (1, 8)), rng.uniform(0, 1, (1, 8))
        s.store_features(t_row, raw, norm)
        t_sess = t_row - t0_s + offset_s
        ref["rms"].append((t_sess, raw))
        ref["features"].append((t_sess, norm))
    s.flush_rows()
    (batches,) = w.calls
    assert [b[0] for b in batches] == ["emg", "rms", "features"]
    got = {b[0]: b for b in batches}
    for stream, parts in ref.items():
        _, t, rows = got[stream]
        assert t.tobytes() == np.concatenate([p[0] for p in parts]).tobytes()
        assert rows.tobytes() == np.concatenate([p[1] for p in parts]).tobytes()
        assert rows.dtype == np.float64


@pytest.mark.parametrize("skip", [(), (0,), (3,), (0, 2, 5)])
def test_features_missing_their_normalised_rows_get_their_own_times(
    skip: tuple[int, ...],
) -> None:
    # Parts without normalised rows (no normaliser yet) leave ``features`` shorter
    # than ``rms``: its times are then its own parts', not ``rms``' joined block.
    t0_s, offset_s = 987.654321, 0.7
    s, w = _session(t0_s, offset_s)
    rng = np.random.default_rng(len(skip))
    ref: dict[str, list[np.ndarray]] = {"rms": [], "features": []}
    for k in range(6):
        t_row = t0_s + np.array([0.04 * k + rng.uniform(0, 0.01)])
        raw, norm = rng.uniform(0, 50, (1, 8)), rng.uniform(0, 1, (1, 8))
        s.store_features(t_row, raw, None if k in skip else norm)
        ref["rms"].append(t_row - t0_s + offset_s)
        if k not in skip:
            ref["features"].append(t_row - t0_s + offset_s)
    s.flush_rows()
    (batches,) = w.calls
    got = {b[0]: b for b in batches}
    for stream, parts in ref.items():
        assert got[stream][1].tobytes() == np.concatenate(parts).tobytes()
        assert got[stream][2].shape == (len(parts), 8)
