"""``RowBuffer.reserve``/``commit`` (rows written as a block) hand the sink the same
batches as ``row`` one at a time: the same flush points, times and values."""

from __future__ import annotations

import numpy as np
import pytest

import server.runtime._buffer as buffer_module
from server.runtime._buffer import RowBuffer


def _batches() -> tuple[RowBuffer, list[tuple[bytes, bytes]]]:
    got: list[tuple[bytes, bytes]] = []

    def sink(t_s: np.ndarray, rows: np.ndarray) -> None:
        got.append((t_s.tobytes(), rows.tobytes()))

    return RowBuffer(["a", "b"], sink, flush_rows=7), got


@pytest.mark.parametrize("max_views", [4096, 3, 0])
def test_blocks_give_the_batches_of_single_rows(
    max_views: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    # reserve hands out cached views again (0: none cached, 3: a few, then sliced)
    monkeypatch.setattr(buffer_module, "_MAX_VIEWS", max_views)
    single, by_row = _batches()
    block, by_block = _batches()
    rng = np.random.default_rng(0)
    t = 0
    for _ in range(40):
        n = int(rng.integers(0, 12))
        times = np.arange(t, t + n) * 1e-3
        values = rng.normal(size=(n, 2))
        for i in range(n):
            r = single.row(float(times[i]))
            r[0] = values[i, 0]
            if i % 3:  # a column left unset stays NaN in both
                r[1] = values[i, 1]
        i = 0
        while i < n:
            t_blk, rows = block.reserve(n - i)
            m = len(rows)
            assert m > 0
            rows[:] = np.nan
            rows[:, 0] = values[i : i + m, 0]
            keep = np.arange(i, i + m) % 3 != 0
            rows[keep, 1] = values[i : i + m][keep, 1]
            t_blk[:] = times[i : i + m]
            block.commit(m)
            i += m
        t += n
        if rng.random() < 0.2:
            single.flush()
            block.flush()
    single.flush()
    block.flush()
    assert by_block == by_row and len(by_row) > 20
    assert block.rows_total == single.rows_total


def test_nothing_reserved_flushes_nothing_and_commit_checks_its_count() -> None:
    buf, got = _batches()
    for i in range(7):
        buf.row(i * 1e-3)
    _, rows = buf.reserve(0)
    assert rows.shape == (0, 2) and got == []  # full, but no row is started
    _, rows = buf.reserve(3)
    assert len(got) == 1 and rows.shape == (3, 2)
    with pytest.raises(ValueError, match="8 rows"):
        buf.commit(8)
