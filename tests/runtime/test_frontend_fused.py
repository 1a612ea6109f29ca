"""The front end's fused read of the virtual participant (``EmgFrontEnd._read_fused``:
``VirtualParticipantSource.read_features``, one compiled call for the participant's
read and the features' ``live_step``) against the path it replaces, kept as the
reference: ``_read_once`` with ``source.read()`` and ``LivePipeline.process``
(``_fused = False``). Same participant, seed, screen and poll times through both:
every raw sample and time, feature row and time, normalised row, the measured angle,
the watchdog's word, and the quality and feature states afterwards, bit for bit."""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from server.features import LivePipeline, Normalizer
from server.participants import ScreenView, VirtualParticipantSource, get_profile, make_individual
from server.runtime._config import EngineConfig
from server.runtime._frontend import EmgFrontEnd

TICK_S = 0.016


def _screen(clock: list[float], cue_from_s: float | None) -> Callable[[], Any]:
    """Targets that change every 1.5 s, a cursor on a sine; from ``cue_from_s`` on, for
    2 s, a cue to follow (the Python ticks), then reaching again; pairs and views."""

    def screen() -> Any:
        t = clock[0]
        if cue_from_s is not None and cue_from_s <= t < cue_from_s + 2.0:
            return ScreenView(cue_rad=(0.3 * math.sin(t), 0.0), instruction="stiff")
        target = 0.35 if int(t / 1.5) % 2 == 0 else -0.2
        cursor = 0.05 + 0.1 * math.sin(t)
        if int(t / 0.7) % 3 == 0:  # the engine's trial screens hand over a pair
            return (cursor, target)
        return ScreenView(cursor_rad=cursor, target_rad=target)

    return screen


def _front_end(
    fused: bool, seed: int, cue_from_s: float | None, rails: tuple[float, float]
) -> tuple[EmgFrontEnd, list[float], list[bytes]]:
    clock = [0.0]
    ind = make_individual(get_profile("able"), seed)
    src = VirtualParticipantSource(ind, _screen(clock, cue_from_s), clock=lambda: clock[0])
    src.start()
    raw: list[bytes] = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the 20-500 Hz band clamped at 200 Hz
        fe = EmgFrontEnd(
            src,
            EngineConfig().feature_config(src.fs_hz),
            on_raw=lambda t, x: raw.extend((t.tobytes(), x.tobytes())),
            on_connection=lambda ev: raw.append(repr(ev).encode()),
            rails=rails,
        )
    assert fe._fused  # the virtual participant takes the fused read
    fe._fused = fused
    return fe, clock, raw


def _poll_times(n_ticks: int) -> list[float]:
    """The engine's 16 ms ticks, with a few reads between ticks (no new EMG tick),
    repeated times, and gaps of 0.3-1.2 s (long chunks: the EMG's numpy path and the
    features' general path)."""
    times, t = [], 0.0
    for k in range(n_ticks):
        if k % 97 == 50:
            t += 0.3 + 0.3 * (k % 4)
        elif k % 13 == 5:
            t += 0.0004
        elif k % 17 != 3:
            t += TICK_S
        times.append(t)
    return times


def _run(
    fused: bool,
    seed: int = 3,
    n_ticks: int = 1600,
    cue_from_s: float | None = 6.0,
    rails: tuple[float, float] = (-128.0, 127.0),
) -> tuple[list[bytes], EmgFrontEnd]:
    fe, clock, raw = _front_end(fused, seed, cue_from_s, rails)
    norm = Normalizer(max_per_channel=(30.0,) * fe.n_channels, floor=0.005)
    out: list[bytes] = []
    for now in _poll_times(n_ticks):
        clock[0] = now
        o = fe.poll(now)
        out += [
            repr((o.n_new, o.arrival_s, o.last_sample_t_s, o.watchdog)).encode(),
            o.rows.tobytes(),
            repr(o.rows.shape).encode(),
            o.row_t_s.tobytes(),
            repr(fe.measured_angle).encode(),
            fe.latest_rms.tobytes(),
        ]
        if o.rows.shape[0]:
            out.append(norm.apply(o.rows).tobytes())
    return raw + out, fe


def _states(fe: EmgFrontEnd) -> list[Any]:
    q, f = fe.quality, fe.features
    zi = None if f.zi is None else f.zi.tobytes()
    return [
        q.report.to_dict(), q.last.tobytes(), q.last_t_s, q.run.tobytes(),
        zi, f.ring.tobytes(), f.n_seen, fe.samples_total,
    ]  # fmt: skip


def test_fused_reads_give_what_the_reference_path_gives() -> None:
    got, fe = _run(True)
    want, ref = _run(False)
    assert len(got) == len(want)
    assert got == want
    assert _states(fe) == _states(ref)
    assert fe.samples_total > 4000  # the run streamed (about 200 Hz over ~30 s)


def test_a_chunk_the_fast_path_refuses_goes_through_the_quality_stage() -> None:
    # Rails well inside the int8 range: many chunks have a sample "at the rail", which
    # live_step refuses (nothing touched) and the quality stage handles.
    got, fe = _run(True, seed=5, n_ticks=500, cue_from_s=None, rails=(-6.0, 6.0))
    want, ref = _run(False, seed=5, n_ticks=500, cue_from_s=None, rails=(-6.0, 6.0))
    assert got == want
    assert _states(fe) == _states(ref)
    assert sum(fe.quality.report.n_saturated) > 0  # the general path did run


def test_clean_chunks_skip_the_pipelines_process(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = {"n": 0}
    process = LivePipeline.process

    def counted(self: LivePipeline, t_s: np.ndarray, samples: np.ndarray) -> Any:
        calls["n"] += 1
        return process(self, t_s, samples)

    monkeypatch.setattr(LivePipeline, "process", counted)
    _run(True, n_ticks=400, cue_from_s=None)
    fused = calls["n"]
    calls["n"] = 0
    _run(False, n_ticks=400, cue_from_s=None)
    # only the first chunk (no filter state yet) and the long chunks after the gaps
    # (the EMG's numpy path, or too long for live_step): at most 1 + 2 per gap
    gaps = sum(1 for k in range(400) if k % 97 == 50)
    assert fused <= 1 + 2 * gaps
    assert calls["n"] > 300  # the reference: every read with samples


def test_read_features_without_fast_arguments_is_read() -> None:
    def make() -> tuple[VirtualParticipantSource, list[float]]:
        clock = [0.0]
        src = VirtualParticipantSource(
            make_individual(get_profile("able"), 2),
            _screen(clock, None),
            clock=lambda: clock[0],
        )
        src.start()
        return src, clock

    a, ca = make()
    b, cb = make()
    for now in _poll_times(300):
        ca[0] = cb[0] = now
        t, x, k = a.read_features(())
        chunk = b.read()
        assert k < 0
        assert t.tobytes() == chunk.t_s.tobytes() and x.tobytes() == chunk.samples.tobytes()
        assert a.measured_angle == b.measured_angle


def test_the_reader_thread_takes_the_fused_read() -> None:
    # _read_once (the reader thread's read) goes through _read_fused: its reads, drained
    # as the loop drains them, give what inline polls give.
    fe, clock, raw = _front_end(True, 4, None, (-128.0, 127.0))
    ref, rclock, rraw = _front_end(False, 4, None, (-128.0, 127.0))
    for now in _poll_times(300):
        clock[0] = rclock[0] = now
        fe._queue.append(fe._read_once(now))
        n, rows, times = fe._drain()
        o = ref.poll(now)
        assert n == o.n_new
        assert rows.tobytes() == o.rows.tobytes() and times.tobytes() == o.row_t_s.tobytes()
    assert raw == rraw
    assert _states(fe) == _states(ref)
