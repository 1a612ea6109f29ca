"""The live chain of one stream: quality stage, then streaming features, per read.

``check_quality`` followed by ``features_stream`` costs ~45 µs of Python and
numpy overhead for the engine's chunks of 2-4 samples (validation, a dozen tiny
array operations, four new frozen state objects per read). ``LivePipeline`` gives
the same rows, times and states with one compiled call per read when the chunk
is clean (``_kernel.clean_stream_step``: the quality stage's own clean-chunk test,
then the very ``stream_step`` of ``features_stream``), and falls back to the two
pure functions for anything else (non-finite values, gaps, backward steps, a
sample at a rail, the first chunk, bad shapes: same results, same errors).

Between reads the states live in mutable arrays owned here; ``quality`` and
``features`` build the immutable ``QualityState``/``FeatureState`` the pure
functions would have returned (copies: nothing handed out is mutated later).
A lock makes that safe when another thread reads them while a reader thread
processes (the runtime's real-clock front end).
"""

from __future__ import annotations

import threading
from dataclasses import replace

import numpy as np

from ._kernel import clean_stream_step
from ._quality import QualityReport, QualityState, check_quality
from ._stream import _NO_SOS, FeatureState, features_stream


class LivePipeline:
    """Quality stage and streaming RMS of one live stream (state kept between reads)."""

    def __init__(self, quality: QualityState, features: FeatureState) -> None:
        if quality.last.shape[0] != features.n_channels:
            raise ValueError("quality and features states have different channel counts")
        self._lock = threading.Lock()
        self._adopt_quality(quality)
        self._adopt_features(features)
        qc = quality.config
        self._gap_s = qc.gap_factor / qc.fs_hz  # as _quality._clean_chunk computes it
        self._check_lo = qc.rail_lo is not None
        self._check_hi = qc.rail_hi is not None
        self._rail_lo = 0.0 if qc.rail_lo is None else float(qc.rail_lo)
        self._rail_hi = 0.0 if qc.rail_hi is None else float(qc.rail_hi)
        fc = features.config
        self._window_n, self._step_n = fc.window_n, fc.step_n
        self._sos = _NO_SOS if features.design is None else features.design.sos
        # warm the compiled fast path now (numba's cache), not in the first live read
        c = features.n_channels
        clean_stream_step(
            np.zeros(0),
            np.zeros((0, c)),
            0.0,
            False,
            1.0,
            False,
            0.0,
            False,
            0.0,
            self._sos,
            np.zeros((self._sos.shape[0], 2, c)),
            np.zeros((0, c)),
            0,
            self._window_n,
            self._step_n,
        )

    # ----- the states, as the pure functions would have returned them -----------------

    def _adopt_quality(self, q: QualityState) -> None:
        self._q = q  # valid when self._n_pending == 0
        self._n_pending = 0  # clean samples since _q: n_in and n_out both grow by them
        self._last_t_s = q.last_t_s
        self._last = q.last

    def _adopt_features(self, f: FeatureState) -> None:
        self._f = f  # its config, design, t0_s; zi/ring/n_seen are kept below
        # own C-ordered copy, updated in place by the kernel (None: no sample yet)
        zi = np.zeros((0, 2, f.n_channels)) if f.design is None else f.zi
        self._zi = None if zi is None else np.array(zi, dtype=np.float64, order="C")
        self._ring = f.ring
        self._n_seen = f.n_seen

    @property
    def quality(self) -> QualityState:
        """The quality stage's state after the last read (as ``check_quality`` returns it)."""
        with self._lock:
            return self._quality()

    def _quality(self) -> QualityState:
        if self._n_pending:
            q, k = self._q, self._n_pending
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
            self._q = QualityState(q.config, self._last, self._last_t_s, run, report)
            self._n_pending = 0
        return self._q

    @property
    def features(self) -> FeatureState:
        """The streaming features' state after the last read (as ``features_stream``)."""
        with self._lock:
            return self._features()

    def _features(self) -> FeatureState:
        f = self._f
        if f.n_seen != self._n_seen or f.ring is not self._ring:
            zi = None if f.design is None or self._zi is None else self._zi.copy()
            f = replace(f, zi=zi, ring=self._ring, n_seen=self._n_seen)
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
        t = np.asarray(t_s, dtype=np.float64)
        x = np.asarray(samples, dtype=np.float64)
        n = x.shape[0] if x.ndim == 2 else -1
        zi = self._zi
        if n > 0 and zi is not None and x.shape[1] == self._f.n_channels and t.shape == (n,):
            last_t = self._last_t_s
            ok, rows, times, ring = clean_stream_step(
                t,
                x,
                0.0 if last_t is None else last_t,
                last_t is not None,
                self._gap_s,
                self._check_lo,
                self._rail_lo,
                self._check_hi,
                self._rail_hi,
                self._sos,
                zi,
                self._ring,
                self._n_seen,
                self._window_n,
                self._step_n,
            )
            if ok:
                self._n_pending += n
                self._last = x[-1].copy()  # the caller may reuse its array
                self._last_t_s = float(t[-1])
                self._ring = ring
                self._n_seen += n
                return rows, times
        return self._general(t, x)

    def _general(self, t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        clean, q = check_quality(t, x, self._quality())
        self._adopt_quality(q)
        c = self._f.n_channels
        if not clean.samples.shape[0]:
            return np.zeros((0, c)), np.zeros(0)
        rows, times, f = features_stream(clean.samples, self._features(), t_s=clean.t_s)
        self._adopt_features(f)
        return rows, times
