"""Row buffers that collect loop-rate samples and hand them to storage in batches.

The loop writes one row per 1 ms step into a preallocated array (no allocation per
row); every ``flush_rows`` rows (or on demand) a copy goes to the sink as
``(t_s (n,), rows (n, columns))``, the row block ``SessionWriter.append_rows`` takes
(one copy of the block, not one array per column: the hand-off runs every few ticks).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

# reserve's cached views at most (a tick's blocks use a few dozen; odd sizes beyond
# this bound are sliced each time)
_MAX_VIEWS = 4096

Sink = Callable[[np.ndarray, np.ndarray], None]  # (t_s (n,), rows (n, columns)), both copies


class RowBuffer:
    """Fixed-column float64 row buffer with batched hand-off.

    ``columns`` the column names (``t_s`` excluded); ``sink(t_s, rows)`` receives
    copies, ``rows`` with the columns in ``columns``' order. ``rows_total`` counts
    every row ever written (tests count samples).
    """

    def __init__(self, columns: Sequence[str], sink: Sink, flush_rows: int = 20) -> None:
        if flush_rows < 1:
            raise ValueError(f"RowBuffer: flush_rows must be >= 1, got {flush_rows}")
        self.columns = tuple(columns)
        self.index = {name: i for i, name in enumerate(self.columns)}
        self._sink = sink
        self._flush_rows = int(flush_rows)
        self._t = np.empty(flush_rows, dtype=np.float64)
        self._rows = np.full((flush_rows, len(self.columns)), np.nan)
        self._n = 0
        self.rows_total = 0
        self._views: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}

    def row(self, t_s: float) -> np.ndarray:
        """Start a row at ``t_s``; returns the row view (pre-filled with NaN) to fill by
        index (``buffer.index[name]``). Flushes first when the buffer is full."""
        if self._n == self._flush_rows:
            self.flush()
        i = self._n
        self._n += 1
        self.rows_total += 1
        self._t[i] = t_s
        r: np.ndarray = self._rows[i]
        r.fill(np.nan)
        return r

    def reserve(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Views of the next ``m = min(n, free)`` rows to fill as a block: ``t_s`` (m,)
        and ``rows`` (m, columns), NOT pre-filled (the writer sets every column), then
        ``commit(k)`` keeps the first k. Flushes first when the buffer is full and rows
        are wanted, exactly where ``row`` would, so the batches the sink gets are the
        same as row by row. ``n`` = 0 flushes nothing and returns empty views.

        The views of each (start, length) are made once and handed out again: the
        buffer's arrays live as long as it does, and a tick's block starts at the same
        few offsets every pass (two slices cost more than the look-up)."""
        i = self._n
        if n > 0 and i == self._flush_rows:
            self.flush()
            i = 0
        free = self._flush_rows - i
        key = (i, n if n < free else free)
        views = self._views.get(key)
        if views is None:
            m = key[1]
            views = (self._t[i : i + m], self._rows[i : i + m])
            if len(self._views) < _MAX_VIEWS:
                self._views[key] = views
        return views

    def commit(self, k: int) -> None:
        """Keep the first ``k`` rows of the last ``reserve`` (their ``t_s`` and columns
        written by the caller)."""
        if not 0 <= k <= self._flush_rows - self._n:
            raise ValueError(f"RowBuffer.commit: {k} rows, {self._flush_rows - self._n} free")
        self._n += k
        self.rows_total += k

    def flush(self) -> None:
        """Hand the buffered rows to the sink (nothing if empty)."""
        n = self._n
        if n == 0:
            return
        self._n = 0
        self._sink(self._t[:n].copy(), self._rows[:n].copy())

    def __len__(self) -> int:
        return self._n
