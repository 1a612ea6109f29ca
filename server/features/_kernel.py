"""Compiled inner loops of the streaming pipeline (numba).

scipy's ``sosfilt`` costs ~100 µs of Python overhead per call, which dominates
live chunks of a few samples; this kernel does the same direct-form-II
transposed recursion (the one scipy implements), the rectification and the
window sums in one pass. The batch path keeps scipy, so the two are checked
against each other.
"""

from __future__ import annotations

import numba
import numpy as np
from numba.extending import register_jitable


@register_jitable
def _filter_squares(
    x: np.ndarray, sos: np.ndarray, zi: np.ndarray, buf: np.ndarray, r: int
) -> None:
    """Rows ``r .. r + n - 1`` of ``buf``: ``x`` (n, c) through the SOS cascade from ``zi``
    (updated in place), direct form II transposed as ``scipy.signal.sosfilt``, rectified
    and squared."""
    n, c = x.shape
    ns = sos.shape[0]
    for i in range(n):
        for ch in range(c):
            v = x[i, ch]
            for s in range(ns):
                y = sos[s, 0] * v + zi[s, 0, ch]
                zi[s, 0, ch] = sos[s, 1] * v - sos[s, 4] * y + zi[s, 1, ch]
                zi[s, 1, ch] = sos[s, 2] * v - sos[s, 5] * y
                v = y
            a = abs(v)  # full-wave rectification
            buf[r + i, ch] = a * a


@register_jitable
def _window_rms(
    buf: np.ndarray, r: int, n: int, n_seen: int, window_n: int, step_n: int,
    rows: np.ndarray, ends: np.ndarray,
) -> int:  # fmt: skip
    """The RMS of every window ending in the ``n`` new rows of ``buf`` (after its ``r``
    ring rows; global sample ``n_seen`` is row ``r``) into ``rows``, the global index of
    each window's last sample into ``ends``; returns how many."""
    c = buf.shape[1]
    first_end = window_n - 1
    e = first_end
    if n_seen > first_end:
        e = first_end + ((n_seen - first_end + step_n - 1) // step_n) * step_n
    k = 0
    buf_start = n_seen - r
    while e < n_seen + n:
        start = e - window_n + 1 - buf_start
        for ch in range(c):
            acc = 0.0
            for j in range(window_n):
                acc += buf[start + j, ch]
            rows[k, ch] = np.sqrt(acc / window_n)
        ends[k] = e
        k += 1
        e += step_n
    return k


@numba.njit(cache=True)
def stream_step(
    x: np.ndarray,
    sos: np.ndarray,
    zi: np.ndarray,
    ring: np.ndarray,
    n_seen: int,
    window_n: int,
    step_n: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Filter ``x`` (n, c) with ``sos`` (ns, 6) from state ``zi`` (ns, 2, c) (updated in
    place), square the rectified output and return ``(rows (k, c), ends (k,), ring)``:
    the RMS of every window ending in this chunk, the global index of each window's
    last sample, and the last ``window_n - 1`` squared samples for the next call."""
    n, c = x.shape
    r = ring.shape[0]
    buf = np.empty((r + n, c))
    buf[:r] = ring
    _filter_squares(x, sos, zi, buf, r)
    k_max = (n + step_n - 1) // step_n + 1
    rows = np.empty((k_max, c))
    ends = np.empty(k_max, dtype=np.int64)
    k = _window_rms(buf, r, n, n_seen, window_n, step_n, rows, ends)
    keep = min(window_n - 1, r + n)
    return rows[:k].copy(), ends[:k].copy(), buf[r + n - keep :].copy()


@numba.njit(cache=True, nogil=True)
def normalise_into(r: np.ndarray, maxima: np.ndarray, floor: float, out: np.ndarray) -> bool:
    """``out[:] = clip(r / maxima, floor, 1)`` for rows ``r`` (k, c) (any layout) and
    ``maxima`` (c,), as numpy's division and clip compute it (a value below ``floor``
    becomes ``floor``, above 1 becomes 1); False (``out`` partly written) if ``r`` has
    a non-finite value. Writing into the caller's ``out`` and returning a plain bool
    costs about 1 µs per call less than returning a new array in a tuple."""
    k, c = r.shape
    for i in range(k):
        for j in range(c):
            v = r[i, j]
            if not np.isfinite(v):
                return False
            v = v / maxima[j]
            if v < floor:
                v = floor
            elif v > 1.0:
                v = 1.0
            out[i, j] = v
    return True


# Slots of ``live_step``'s packed state: floats LF, integers LI. After its N_LF slots LF
# holds the quality stage's last sample (c,) and then the rows' times (k_cap,); after its
# N_LI slots LI holds the rows' end indices (k_cap,); ``work`` holds the ring and the new
# squared samples in its first LI[LI_ROWS0] rows and the RMS rows after them. Three
# arrays instead of seven: numba unboxes each array argument at every call (~0.15 µs).
LF_LAST_T, LF_GAP, LF_RAIL_LO, LF_RAIL_HI = 0, 1, 2, 3
N_LF = 4
LI_HAS_LAST, LI_CHECK_LO, LI_CHECK_HI, LI_N_SEEN, LI_RING_N, LI_WINDOW, LI_STEP = range(7)
LI_N_PENDING, LI_ROWS0 = 7, 8
N_LI = 9
LIVE_NOT_CLEAN, LIVE_TOO_LONG = -1, -2


@numba.njit(cache=True, nogil=True)
def live_step(
    t: np.ndarray, x: np.ndarray, LF: np.ndarray, LI: np.ndarray, sos: np.ndarray,
    zi: np.ndarray, work: np.ndarray,
) -> int:  # fmt: skip
    """The live fast path, on preallocated state updated in place. If the chunk ``t``
    (n,) [s], ``x`` (n, c) has nothing for the quality stage to handle (finite times and
    samples, every step from the last sample's time (if any) in (0, gap], no sample at a
    checked rail), it runs ``stream_step``'s arithmetic and returns the number k of
    windows this chunk completes, their RMS in ``work[LI[LI_ROWS0]:][:k]`` and the
    times of their last samples in ``LF[N_LF + c:][:k]``; or ``LIVE_NOT_CLEAN`` (the
    quality stage has something to handle) / ``LIVE_TOO_LONG`` (the chunk does not fit
    ``work``), with nothing touched.

    ``work[:LI[LI_ROWS0]]`` (W - 1 + cap, c) holds the ring of the last squared samples
    in its first ``LI[LI_RING_N]`` rows (``stream_step``'s ``ring``); the new squared
    samples go after it and the windows are summed from there, in ``stream_step``'s
    order. ``LF[N_LF:N_LF + c]`` and ``LF[LF_LAST_T]``: the quality stage's last sample
    and its time."""
    n, c = x.shape
    prev = LF[LF_LAST_T]
    has_last = LI[LI_HAS_LAST] != 0
    gap_s = LF[LF_GAP]
    check_lo, rail_lo = LI[LI_CHECK_LO] != 0, LF[LF_RAIL_LO]
    check_hi, rail_hi = LI[LI_CHECK_HI] != 0, LF[LF_RAIL_HI]
    for i in range(n):
        now = t[i]
        if not np.isfinite(now):
            return LIVE_NOT_CLEAN
        if (i > 0 or has_last) and not (0.0 < now - prev <= gap_s):
            return LIVE_NOT_CLEAN
        prev = now
        for ch in range(c):
            v = x[i, ch]
            if not np.isfinite(v):
                return LIVE_NOT_CLEAN
            if (check_lo and v <= rail_lo) or (check_hi and v >= rail_hi):
                return LIVE_NOT_CLEAN
    r = LI[LI_RING_N]
    rows0 = LI[LI_ROWS0]
    rows_out = work[rows0:]
    times_out = LF[N_LF + c :]
    ends_out = LI[N_LI:]
    window_n, step_n, n_seen = LI[LI_WINDOW], LI[LI_STEP], LI[LI_N_SEEN]
    if r + n > rows0 or (n + step_n - 1) // step_n + 1 > rows_out.shape[0]:
        return LIVE_TOO_LONG
    _filter_squares(x, sos, zi, work, r)
    k = _window_rms(work, r, n, n_seen, window_n, step_n, rows_out, ends_out)
    for i in range(k):
        times_out[i] = t[ends_out[i] - n_seen]
    keep = min(window_n - 1, r + n)
    src = r + n - keep
    for i in range(keep):  # src >= i: a forward copy never overwrites what it reads
        for ch in range(c):
            work[i, ch] = work[src + i, ch]
    for ch in range(c):
        LF[N_LF + ch] = x[n - 1, ch]
    LF[LF_LAST_T] = t[n - 1]
    LI[LI_HAS_LAST] = 1
    LI[LI_N_SEEN] = n_seen + n
    LI[LI_RING_N] = keep
    LI[LI_N_PENDING] += n
    return k


@numba.njit(cache=True, nogil=True, inline="always")
def live_views(
    LW: np.ndarray, LI: np.ndarray, zi: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(LF, sos, work): ``live_step``'s float arguments as views of the one vector ``LW``
    that holds them, in that order (``LivePipeline``: a compiled read that runs
    ``live_step`` takes one array for three). Sizes from ``LI`` (its k_cap slots after
    N_LI, the rows before the RMS rows at LI_ROWS0) and ``zi`` (ns, 2, c)."""
    ns, c = zi.shape[0], zi.shape[2]
    k_cap = LI.shape[0] - N_LI
    n_lf = N_LF + c + k_cap
    o = n_lf + 6 * ns
    return LW[:n_lf], LW[n_lf:o].reshape((ns, 6)), LW[o:].reshape((LI[LI_ROWS0] + k_cap, c))
