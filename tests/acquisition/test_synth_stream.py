"""TickEmgSynth (one compiled call per read) gives the samples of the pure path.

The reference is what the virtual participant's read did before it (commit a3baf63,
server/participants/_source.py ``read``): the nearest tick's drives by numpy
expressions, then ``synthesize_emg_stream`` with the source's Generator, chunk by
chunk. Equality is of the bytes, for reads of 0-11 packets, packets of 1, 2 and 3
samples (chunk sizes with either fused form, and above the fused sizes), and with
the numpy path forced for every size.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from server.acquisition import (
    SyntheticEmgConfig,
    TickEmgSynth,
    _synth_stream,
    synthesize_emg_stream,
)
from server.acquisition._synth_stream import MAX_FUSED_SAMPLES, mixing_forms


class _Reference:
    """The pre-TickEmgSynth read: per-element numpy, ``synthesize_emg_stream``."""

    def __init__(self, config: SyntheticEmgConfig, seed: int, t0: float, dt: float, ps: int):
        self.config, self.t0, self.dt, self.ps = config, t0, dt, ps
        self.rng = np.random.default_rng(seed)
        self.state = None
        self.j, self.k0 = 0, 0
        self.drives: list[tuple[float, float]] = []

    def read(self, now: float) -> tuple[np.ndarray, np.ndarray]:
        fs = self.config.fs_hz
        n_due = math.floor((now - self.t0) * fs + 1e-9) + 1
        n_new = ((n_due - self.j) // self.ps) * self.ps
        if n_new <= 0:
            return np.zeros(0), np.zeros((0, self.config.n_channels))
        j = np.arange(self.j, self.j + n_new)
        self.j += n_new
        ks = np.rint(j / (fs * self.dt)).astype(np.int64) - self.k0
        ks = np.clip(ks, 0, len(self.drives) - 1)
        d = np.asarray(self.drives)[ks]
        keep = int(ks[-1])
        self.k0 += keep
        del self.drives[:keep]
        x, self.state = synthesize_emg_stream(d, self.config, self.rng, self.state)
        return self.t0 + j / fs, x


def _drive(rng: np.random.Generator) -> tuple[float, float]:
    """A tick's drives: mostly smooth values, some exact 0 and 1."""
    a, b = rng.uniform(0.0, 1.0, 2) ** 2
    if rng.uniform() < 0.05:
        a = 0.0
    if rng.uniform() < 0.05:
        b = 1.0
    return float(a), float(b)


def _run(config: SyntheticEmgConfig, ps: int, forms: np.ndarray | None, seed: int) -> int:
    t0, dt = 3.217, 0.001
    ref = _Reference(config, seed, t0, dt, ps)
    syn = TickEmgSynth(
        config, np.random.default_rng(seed), t0_s=t0, dt_s=dt, packet_samples=ps, forms=forms
    )
    buf, n_buf = np.zeros((4096, 2)), 0
    rng = np.random.default_rng(seed + 1)
    k, n_samples = 0, 0
    while k < 12_000:
        step = int(rng.integers(0, 56))  # 0-55 ms: up to 11 samples at 200 Hz
        for _ in range(step):
            d = _drive(rng)
            ref.drives.append(d)
            buf[n_buf] = d
            n_buf += 1
        k += step
        now = t0 + (k - 1) * dt
        t_ref, x_ref = ref.read(now)
        t, x = syn.read(now, buf, n_buf)
        n_buf = syn.n_drives
        assert t.tobytes() == t_ref.tobytes() and x.tobytes() == x_ref.tobytes(), f"tick {k}"
        assert np.array_equal(buf[:n_buf], np.asarray(ref.drives).reshape(-1, 2))
        n_samples += t.shape[0]
    state = syn.state
    assert state is not None and ref.state is not None
    assert np.array_equal(state.zi, ref.state.zi)
    return n_samples


CONFIGS = [
    SyntheticEmgConfig(source_channels=(3, 7), gain=37.317, crosstalk=0.3141),  # participant
    SyntheticEmgConfig(gain=400.0),  # both rails often
    SyntheticEmgConfig(quantize_int8=False, crosstalk=0.55, crosstalk_reach=4),
]


@pytest.mark.parametrize("config", CONFIGS, ids=["participant", "saturating", "raw"])
@pytest.mark.parametrize("ps", [1, 2, 3])
def test_reads_are_bitwise_the_pure_synthesis(config: SyntheticEmgConfig, ps: int) -> None:
    assert _run(config, ps, None, 11) > 2000


def test_the_numpy_path_for_every_size_is_bitwise_too() -> None:
    none = np.full(MAX_FUSED_SAMPLES + 1, -1, dtype=np.int64)
    assert _run(CONFIGS[0], 2, none, 12) > 2000


def test_mixing_forms_are_measured_not_assumed() -> None:
    """The forms found reproduce numpy's matmul; the other form for a size does not
    (so a wrong form would be caught: on the unquantised stream, where a last bit shows;
    int8 rounding hides nearly all of them)."""
    config = CONFIGS[2]
    forms = mixing_forms(config)
    assert forms.shape == (MAX_FUSED_SAMPLES + 1,) and forms[0] == -1
    assert set(forms[1:].tolist()) <= {-1, 0, 1}
    known = [n for n in range(1, MAX_FUSED_SAMPLES + 1) if forms[n] >= 0]
    if not known:
        pytest.skip("no fused form equals this machine's matmul: the numpy path is used")
    wrong = forms.copy()
    wrong[known] = 1 - forms[known]
    with pytest.raises(AssertionError):
        _run(config, 2, wrong, 13)


def test_invalid_drives_raise_by_name_and_the_stream_goes_on_as_before() -> None:
    config = CONFIGS[0]
    t0, dt = 0.0, 0.001
    ref = _Reference(config, 5, t0, dt, 2)
    syn = TickEmgSynth(config, np.random.default_rng(5), t0_s=t0, dt_s=dt, packet_samples=2)
    buf, n_buf = np.zeros((256, 2)), 0
    for k in range(1, 200):
        d = (math.nan, 0.5) if k == 60 else (0.25, 0.5)
        ref.drives.append(d)
        buf[n_buf] = d
        n_buf += 1
        now = t0 + (k - 1) * dt
        try:
            t_ref, x_ref = ref.read(now)
        except ValueError as exc:
            assert "drives: values must be finite and in [0, 1]" in str(exc)
            with pytest.raises(ValueError, match=r"drives: values must be finite and in \[0, 1\]"):
                syn.read(now, buf, n_buf)
            n_buf = syn.n_drives  # the read dropped the ticks before it raised
            assert np.array_equal(buf[:n_buf], np.asarray(ref.drives).reshape(-1, 2))
            continue
        t, x = syn.read(now, buf, n_buf)
        n_buf = syn.n_drives
        assert t.tobytes() == t_ref.tobytes() and x.tobytes() == x_ref.tobytes()


def test_chunks_handed_out_are_never_written_again(monkeypatch: pytest.MonkeyPatch) -> None:
    """A read's arrays are rows of the output blocks: kept to the end of the run, with
    blocks of 7 samples (a new block every few reads, and reads larger than a block),
    every chunk still holds the reference's samples."""
    monkeypatch.setattr(_synth_stream, "OUT_BLOCK", 7)
    config, t0, dt = CONFIGS[0], 1.5, 0.001
    ref = _Reference(config, 9, t0, dt, 2)
    syn = TickEmgSynth(config, np.random.default_rng(9), t0_s=t0, dt_s=dt, packet_samples=2)
    buf, n_buf = np.zeros((4096, 2)), 0
    rng = np.random.default_rng(10)
    kept, expected = [], []
    k = 0
    while k < 6000:
        step = int(rng.integers(0, 56))  # 0-55 ms: up to 11 samples, above the block
        for _ in range(step):
            d = _drive(rng)
            ref.drives.append(d)
            buf[n_buf] = d
            n_buf += 1
        k += step
        now = t0 + (k - 1) * dt
        kept.append(syn.read(now, buf, n_buf))
        n_buf = syn.n_drives
        expected.append(ref.read(now))
    assert sum(t.shape[0] for t, _ in kept) > 1000
    assert max(t.shape[0] for t, _ in kept) > 7
    for (t, x), (t_ref, x_ref) in zip(kept, expected, strict=True):
        assert t.tobytes() == t_ref.tobytes() and x.tobytes() == x_ref.tobytes()


def test_needs_two_sources() -> None:
    three = SyntheticEmgConfig(source_channels=(0, 3, 6))
    with pytest.raises(ValueError, match="config: needs 2 sources"):
        TickEmgSynth(three, np.random.default_rng(0), t0_s=0.0, dt_s=0.001, packet_samples=2)
