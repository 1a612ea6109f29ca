"""EmgFrontEnd.poll: the inline read and the reader thread's queue give the same output.

The reference is the chain the front end stands for (module doc of
server/runtime/_frontend.py): the source's times mapped to the loop clock (1:1 on
the engine's clock, else by the offset fixed at the first samples), every raw
sample to the raw sink, then ``check_quality`` and ``features_stream`` on it. No
thread runs here: the queue is filled by ``_read_once`` as the reader thread does.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pytest

from server.acquisition import ConnectionState, EmgChunk, EmgSource
from server.features import (
    BandClampWarning,
    FeatureConfig,
    FeatureState,
    QualityConfig,
    QualityState,
    check_quality,
    features_stream,
)
from server.runtime._frontend import EmgFrontEnd

FS = 200.0


class _ChunkSource(EmgSource):
    """Delivers the chunks it is given, one per read, on a time base of choice."""

    fs_hz = FS
    n_channels = 4
    channel_names = ("ch1", "ch2", "ch3", "ch4")

    def __init__(self, chunks: list[tuple[np.ndarray, np.ndarray]], time_base: str) -> None:
        super().__init__(lambda: 0.0)
        self._chunks = list(chunks)
        self._base = time_base
        self.measured_angle: Any = None

    def describe(self) -> dict[str, Any]:
        return {"kind": "chunks", "time_base": self._base}

    def start(self) -> None:
        self._transition(ConnectionState.STREAMING, "connected")

    def read(self) -> EmgChunk:
        if not self._chunks:
            return EmgChunk.empty(4)
        t, x = self._chunks.pop(0)
        return EmgChunk(t, x)

    def stop(self) -> None:
        self._transition(ConnectionState.STOPPED, "stopped")


def _chunks(seed: int, n_chunks: int) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out, k = [], 0
    for _ in range(n_chunks):
        n = int(rng.choice([0, 2, 2, 4, 3, 9]))
        t = 7.125 + (k + np.arange(n)) / FS
        x = np.rint(rng.normal(0.0, 30.0, size=(n, 4)))
        if n and rng.uniform() < 0.03:
            x[0, 1] = np.nan  # the quality stage holds it
        k += n
        out.append((t, x))
    return out


def _front_end(source: _ChunkSource, raw: list[tuple[np.ndarray, np.ndarray]]) -> EmgFrontEnd:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BandClampWarning)
        fe = EmgFrontEnd(
            source,
            FeatureConfig(fs_hz=FS),
            on_raw=lambda t, x: raw.append((t.copy(), x.copy())),
            on_connection=lambda ev: None,
        )
    source.start()
    return fe


@pytest.mark.parametrize("time_base", ["source clock", "recording (first sample = 0)"])
def test_inline_poll_is_the_pure_chain(time_base: str) -> None:
    chunks = _chunks(1, 400)
    raw: list[tuple[np.ndarray, np.ndarray]] = []
    fe = _front_end(_ChunkSource(chunks, time_base), raw)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BandClampWarning)
        f = FeatureState.initial(FeatureConfig(fs_hz=FS), 4)
    q = QualityState.initial(QualityConfig(fs_hz=FS), 4)
    offset = None
    raw_ref = []
    for i, (t, x) in enumerate(chunks):
        now = 100.0 + 0.016 * i
        out = fe.poll(now)
        assert out.n_new == t.shape[0]
        rows_ref, times_ref = np.zeros((0, 4)), np.zeros(0)
        if t.shape[0]:
            if offset is None:
                offset = 0.0 if time_base == "source clock" else now - float(t[-1])
            t_loop = t + offset
            raw_ref.append((t_loop, x))
            clean, q = check_quality(t_loop, x, q)
            if clean.samples.shape[0]:
                rows_ref, times_ref, f = features_stream(clean.samples, f, t_s=clean.t_s)
            assert out.arrival_s == now and out.last_sample_t_s == float(t_loop[-1])
        assert out.rows.tobytes() == rows_ref.tobytes() and out.rows.shape[0] == len(rows_ref)
        assert out.row_t_s.tobytes() == times_ref.tobytes()
    assert len(raw) == len(raw_ref)
    for (t_a, x_a), (t_b, x_b) in zip(raw, raw_ref, strict=True):
        assert t_a.tobytes() == t_b.tobytes() and x_a.tobytes() == x_b.tobytes()
    assert fe.samples_total == sum(t.shape[0] for t, _ in chunks)


def test_queued_reads_give_what_inline_reads_give() -> None:
    chunks = _chunks(2, 300)
    raw_a: list[tuple[np.ndarray, np.ndarray]] = []
    raw_b: list[tuple[np.ndarray, np.ndarray]] = []
    inline = _front_end(_ChunkSource(chunks, "recording"), raw_a)
    queued = _front_end(_ChunkSource(chunks, "recording"), raw_b)
    queued._thread = object()  # type: ignore[assignment]  # poll drains the queue only
    rows_a, rows_b, n_a, n_b = [], [], 0, 0
    for i in range(0, len(chunks), 3):  # three reads queued per tick
        for j in range(3):
            now = 50.0 + 0.005 * (i + j)
            out = inline.poll(now)
            rows_a.append(out.rows.reshape(-1, 4))
            n_a += out.n_new
            queued._queue.append(queued._read_once(now))
        out = queued.poll(now)
        rows_b.append(out.rows.reshape(-1, 4))
        n_b += out.n_new
    assert n_a == n_b > 0
    assert np.concatenate(rows_a).tobytes() == np.concatenate(rows_b).tobytes()
    assert [(t.tobytes(), x.tobytes()) for t, x in raw_a] == [
        (t.tobytes(), x.tobytes()) for t, x in raw_b
    ]


def test_measured_angle_from_the_source() -> None:
    src = _ChunkSource(_chunks(3, 4), "source clock")
    fe = _front_end(src, [])
    src.measured_angle = (0.25, -0.125)
    fe.poll(1.0)
    assert fe.measured_angle == (0.25, -0.125)
    src.measured_angle = 0.5  # a flexion angle alone
    fe.poll(1.1)
    assert fe.measured_angle == (0.5, pytest.approx(float("nan"), nan_ok=True))
