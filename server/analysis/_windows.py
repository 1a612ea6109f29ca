"""Many time windows of one stored stream, read in one pass over the stream.

``SessionStore.read_stream(stream, t0, t1)`` per trial makes SQLite look at every
chunk of the stream for each trial (the query's two one-sided time ranges use no
index): a session of 160 trials at 1 kHz read its ~10 000 state chunks 160 times
(about 40 % of the measures' time). :func:`iter_windows` reads the stream once, in
commit order, and cuts the windows out of it.

It gives exactly what ``read_stream`` gives (the samples with t0 <= t_s <= t1, in
commit order, the same float64 values) when the stream's timestamps never decrease
and the windows come in order of their starts: then each window is one contiguous
run of the stream. Both are checked while reading; if either fails (a stream written
out of order, a NaN time, windows out of order) it raises :class:`NotMonotoneError`,
possibly after some windows were yielded, and the caller reads window by window
instead. The check covers the whole stream, so the generator must be run to its end
(a ``for`` loop does) before its windows can be trusted.

Memory: about one window plus one batch of ``batch_rows`` rows.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Sequence

import numpy as np

from server.storage import SessionStore

BATCH_ROWS = 16_384


class NotMonotoneError(Exception):
    """The stream or the windows are not in time order: read window by window."""


def _cut(
    batches: Sequence[tuple[np.ndarray, np.ndarray]], t0: float, t1: float, n_cols: int
) -> tuple[np.ndarray, np.ndarray]:
    """Samples with t0 <= t <= t1 of the (sorted) batches: ``(t (n,), values (k, n))``."""
    ts, vs = [], []
    for t, v in batches:
        lo = int(np.searchsorted(t, t0, side="left"))
        hi = int(np.searchsorted(t, t1, side="right"))
        if hi > lo:
            ts.append(t[lo:hi])
            vs.append(v[:, lo:hi])
    if not ts:
        return np.empty(0), np.empty((n_cols, 0))
    return np.concatenate(ts), np.concatenate(vs, axis=1)


def iter_windows(
    store: SessionStore,
    stream: str,
    windows: Sequence[tuple[float, float]],
    columns: Sequence[str],
    *,
    batch_rows: int = BATCH_ROWS,
) -> Iterator[tuple[np.ndarray, dict[str, np.ndarray]]]:
    """``store.read_stream(stream, t0, t1, columns)`` for each ``(t0, t1)`` of
    ``windows`` [s], in order, from one pass (see the module docstring).

    Raises:
        NotMonotoneError: the windows' starts decrease, or a timestamp of the stream is
            smaller than the one before it (or NaN); raised at the latest when the
            stream is exhausted.
    """
    names = list(columns)
    starts = [float(a) for a, _ in windows]
    ends = [float(b) for _, b in windows]
    if not all(np.isfinite(starts)) or not all(np.isfinite(ends)):
        raise NotMonotoneError("a window's start or end is not finite")
    if any(b < a for a, b in itertools.pairwise(starts)):
        raise NotMonotoneError("windows do not come in order of their starts")
    pending: list[tuple[np.ndarray, np.ndarray]] = []  # batches that may still be cut
    last_t = -np.inf
    i = 0  # next window to yield

    def ready(upto: float) -> Iterator[tuple[np.ndarray, dict[str, np.ndarray]]]:
        """Yield every window that ends before ``upto`` (no later sample is < upto)."""
        nonlocal i, pending
        while i < len(windows) and ends[i] < upto:
            t, v = _cut(pending, starts[i], ends[i], len(names))
            yield t, {n: np.ascontiguousarray(v[j]) for j, n in enumerate(names)}
            i += 1
            if i < len(windows):
                # No later window starts before this one: drop what lies before it.
                pending = [b for b in pending if b[0][-1] >= starts[i]]

    for t, cols in store.iter_stream(stream, batch_rows, columns=names):
        if not t.shape[0]:
            continue
        # NaN compares false, so it fails this check too.
        if not (t[0] >= last_t and bool(np.all(t[1:] >= t[:-1]))):
            raise NotMonotoneError(f"stream {stream!r}: timestamps decrease or are NaN")
        last_t = float(t[-1])
        # A batch ending before the next window's start holds no sample of any window.
        if i < len(windows) and last_t >= starts[i]:
            values = np.stack([cols[n] for n in names]) if names else np.empty((0, t.shape[0]))
            pending.append((t, values))
        # Every later sample is >= last_t: a window ending before it is complete.
        yield from ready(last_t)
    yield from ready(np.inf)
