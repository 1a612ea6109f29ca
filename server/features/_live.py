"""The live chain of one stream: quality stage, then streaming features, per read.

``check_quality`` followed by ``features_stream`` costs ~45 µs of Python and
numpy overhead for the engine's chunks of 2-4 samples (validation, a dozen tiny
array operations, four new frozen state objects per read). ``LivePipeline`` gives
the same rows, times and states with one compiled call per read when the chunk
is clean (``_kernel.live_step``: the quality stage's own clean-chunk test,
then the very ``stream_step`` of ``features_stream``), and falls back to the two
pure functions for anything else (non-finite values, gaps, backward steps, a
sample at a rail, the first chunk, bad shapes: same results, same errors).

Between reads the states live in preallocated arrays owned here and updated in
place by ``_kernel.live_step`` (the ring of squared samples in a fixed workspace, the
windows written to fixed output rows: no allocation for a read that completes no
window); ``quality`` and ``features`` build the immutable
``QualityState``/``FeatureState`` the pure functions would have returned (copies:
nothing handed out is mutated later).
A lock makes that safe when another thread reads them while a reader thread
processes (the runtime's real-clock front end).
"""

from __future__ import annotations

import threading
from dataclasses import replace

import numpy as np

from ._kernel import (
    LF_GAP,
    LF_LAST_T,
    LF_RAIL_HI,
    LF_RAIL_LO,
    LI_CHECK_HI,
    LI_CHECK_LO,
    LI_HAS_LAST,
    LI_N_PENDING,
    LI_N_SEEN,
    LI_RING_N,
    LI_ROWS0,
    LI_STEP,
    LI_WINDOW,
    N_LF,
    N_LI,
    live_step,
    live_views,
)
from ._quality import QualityReport, QualityState, check_quality
from ._stream import _NO_SOS, FeatureState, features_stream

LIVE_CHUNK_MAX = 64  # samples a read may bring to take the compiled path (engine: 2-8)
_EMPTY_T = np.zeros(0)
_F64 = np.dtype(np.float64)


class LivePipeline:
    """Quality stage and streaming RMS of one live stream (state kept between reads)."""

    def __init__(
        self, quality: QualityState, features: FeatureState, lock: threading.Lock | None = None
    ) -> None:
        """``lock``: the lock to take (default: one of its own); a caller that reads its
        source under a lock of its own may share it, and take one lock per read."""
        if quality.last.shape[0] != features.n_channels:
            raise ValueError("quality and features states have different channel counts")
        self._lock = threading.Lock() if lock is None else lock
        c = self._c = features.n_channels
        fc = features.config
        k_cap = (LIVE_CHUNK_MAX + fc.step_n - 1) // fc.step_n + 1
        rows0 = fc.window_n - 1 + LIVE_CHUNK_MAX
        # live_step's packed state (see _kernel): the named parts are views into it
        sos = _NO_SOS if features.design is None else features.design.sos
        # LF, the filter's sos and work in one vector LW (live_views' layout): a fused
        # read takes one array argument for the three (numba unboxes each, every call)
        self._LW = np.zeros(N_LF + c + k_cap + sos.size + (rows0 + k_cap) * c)
        self._LI = np.zeros(N_LI + k_cap, dtype=np.int64)
        self._LI[LI_ROWS0] = rows0
        self._LF, self._sos, self._work = live_views(
            self._LW, self._LI, np.zeros((sos.shape[0], 2, c))
        )
        self._sos[:] = sos
        self._rows = self._work[rows0:]
        self._times = self._LF[N_LF + c :]
        self._last = self._LF[N_LF : N_LF + c]
        self._empty_rows = np.zeros((0, c))
        self._adopt_quality(quality)
        self._adopt_features(features)
        qc = quality.config
        LF, LI = self._LF, self._LI
        LF[LF_GAP] = qc.gap_factor / qc.fs_hz  # as _quality._clean_chunk computes it
        LI[LI_CHECK_LO], LI[LI_CHECK_HI] = qc.rail_lo is not None, qc.rail_hi is not None
        LF[LF_RAIL_LO] = 0.0 if qc.rail_lo is None else float(qc.rail_lo)
        LF[LF_RAIL_HI] = 0.0 if qc.rail_hi is None else float(qc.rail_hi)
        LI[LI_WINDOW], LI[LI_STEP] = fc.window_n, fc.step_n
        # warm the compiled fast path now (numba's cache), not in the first live read: on
        # copies, so nothing here is changed
        live_step(
            np.zeros(1), np.zeros((1, c)), LF.copy(), LI.copy(), self._sos,
            np.zeros((self._sos.shape[0], 2, c)), self._work.copy(),
        )  # fmt: skip

    # ----- the states, as the pure functions would have returned them -----------------

    def _adopt_quality(self, q: QualityState) -> None:
        self._q = q  # valid when LI[LI_N_PENDING] == 0
        LI = self._LI
        # clean samples since _q: n_in and n_out both grow by them
        LI[LI_N_PENDING] = 0
        LI[LI_HAS_LAST] = q.last_t_s is not None
        self._LF[LF_LAST_T] = 0.0 if q.last_t_s is None else q.last_t_s
        self._last[:] = q.last

    def _adopt_features(self, f: FeatureState) -> None:
        self._f = f  # its config, design, t0_s; zi/ring/n_seen are kept below
        # own C-ordered copy, updated in place by the kernel (None: no sample yet)
        zi = np.zeros((0, 2, f.n_channels)) if f.design is None else f.zi
        self._zi = None if zi is None else np.array(zi, dtype=np.float64, order="C")
        self._fast: tuple[np.ndarray, ...] = ()  # fast_args: (LW, LI, zi)
        if self._zi is not None:
            self._fast = (self._LW, self._LI, self._zi)
        r = f.ring.shape[0]
        self._work[:r] = f.ring
        self._LI[LI_RING_N] = r
        self._LI[LI_N_SEEN] = f.n_seen

    @property
    def quality(self) -> QualityState:
        """The quality stage's state after the last read (as ``check_quality`` returns it)."""
        with self._lock:
            return self._quality()

    def _quality(self) -> QualityState:
        k = int(self._LI[LI_N_PENDING])
        if k:
            q = self._q
            r = q.report
            report = QualityReport(
                r.n_in + k,
                r.n_out + k,
                r.n_nan,
                r.n_dropouts,
                r.n_filled,
                r.n_unfilled,
                r.n_backwards,
                r.n_saturated,
                r.n_saturation_runs,
            )
            # a clean chunk ends any run at a rail (its samples are all off the rails)
            run = np.zeros_like(q.run) if q.run.any() else q.run
            last_t = float(self._LF[LF_LAST_T])
            self._q = QualityState(q.config, self._last.copy(), last_t, run, report)
            self._LI[LI_N_PENDING] = 0
        return self._q

    @property
    def features(self) -> FeatureState:
        """The streaming features' state after the last read (as ``features_stream``)."""
        with self._lock:
            return self._features()

    def _features(self) -> FeatureState:
        f = self._f
        n_seen = int(self._LI[LI_N_SEEN])
        if f.n_seen != n_seen:
            zi = None if f.design is None or self._zi is None else self._zi.copy()
            ring = self._work[: int(self._LI[LI_RING_N])].copy()
            f = replace(f, zi=zi, ring=ring, n_seen=n_seen)
            self._f = f
        return f

    # ----- one read ---------------------------------------------------------------------

    def process(self, t_s: np.ndarray, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One chunk: ``t_s`` (n,) [s], raw ``samples`` (n, c) -> ``(rows (k, c), times (k,))``,
        the RMS rows (input units) of the windows this chunk completes and the times [s]
        of their last samples; exactly ``check_quality`` then ``features_stream``."""
        with self._lock:
            return self._process(t_s, samples)

    def _process(self, t_s: np.ndarray, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t, x = t_s, samples
        if type(t) is not np.ndarray or t.dtype != _F64:  # else asarray gives t itself
            t = np.asarray(t_s, dtype=np.float64)
        if type(x) is not np.ndarray or x.dtype != _F64:
            x = np.asarray(samples, dtype=np.float64)
        shape = x.shape
        zi = self._zi
        if (
            len(shape) == 2
            and shape[0] > 0
            and zi is not None
            and shape[1] == self._c
            and t.shape == (shape[0],)
        ):
            k = live_step(t, x, self._LF, self._LI, self._sos, zi, self._work)
            if k > 0:
                return self._rows[:k].copy(), self._times[:k].copy()
            if k == 0:
                return self._empty_rows, _EMPTY_T
        return self._general(t, x)

    # ----- a read that ran live_step itself (a fused compiled read) --------------------

    @property
    def lock(self) -> threading.Lock:
        """Held around a fused read's ``live_step`` and its :meth:`rows_of`, as
        :meth:`process` holds it (never while calling :meth:`process`)."""
        return self._lock

    @property
    def fast_args(self) -> tuple[np.ndarray, ...]:
        """``live_step``'s state for a compiled read that runs it on its own new samples:
        ``(LW, LI, zi)``, where ``live_views(LW, LI, zi)`` gives its LF, sos and work
        (``live_step(t, x, LF, LI, sos, zi, work)``); empty while
        the fast path cannot apply (before the first sample). A chunk that ``live_step``
        refuses (< 0: nothing touched) goes to :meth:`process` as it is."""
        return self._fast

    def rows_of(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` > 0 rows (k, c) and times (k,) the last ``live_step`` on
        :attr:`fast_args` wrote (copies, as :meth:`process` returns them)."""
        return self._rows[:k].copy(), self._times[:k].copy()

    def _general(self, t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        clean, q = check_quality(t, x, self._quality())
        f0 = self._features()
        self._adopt_quality(q)
        c = self._f.n_channels
        if not clean.samples.shape[0]:
            return np.zeros((0, c)), np.zeros(0)
        rows, times, f = features_stream(clean.samples, f0, t_s=clean.t_s)
        self._adopt_features(f)
        return rows, times
