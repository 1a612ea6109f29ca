"""Synthetic surface EMG from neural drives (pure, seeded).

Amplitude model (per channel k, for drives d_j in [0, 1] of the sources j):

    x_k = gain * sum_j M_kj d_j c_j  +  signal_noise * e_k * n_k  +  noise_floor * f_k
    e_k = gain * sqrt(sum_j M_kj^2 d_j^2)

with c_j a band-limited Gaussian carrier of unit variance (white noise through
a 4th-order Butterworth band-pass, ``carrier_band_hz`` with the upper edge at
most 0.45 fs: 20-90 Hz at 200 Hz, 20-450 Hz at 2 kHz), n_k and f_k white
unit-variance noise, and M the crosstalk matrix: 1 at a source's own channel,
``crosstalk**d`` at channels d = 1 .. ``crosstalk_reach`` away (on a ring, as
on the armband), 0 elsewhere. The carriers are independent, so the expected
RMS of channel k is

    RMS_k = sqrt(gain^2 (1 + signal_noise^2) sum_j M_kj^2 d_j^2 + noise_floor^2),

i.e. proportional to the drive on a source's own channel (when no other source
reaches it), plus the floor in quadrature. ``quantize_int8`` then rounds and
clips to [-128, 127] like the Myo (adds ~1/12 count^2 and saturates large drives).

All random numbers of a chunk come from one ``rng.standard_normal((n, m))``
draw, row by row, and the carrier filter state is carried, so generating a
signal in chunks gives exactly the same samples as in one piece.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator
from scipy import signal

from ._synth_kernel import add_noise_and_quantize, carrier_products, squared_drives

CARRIER_MAX_FRACTION = 0.45  # upper carrier edge at most 0.45 fs (0.9 Nyquist)
INT8_RAILS = (-128.0, 127.0)


class SyntheticEmgConfig(BaseModel):
    """Settings of the EMG synthesiser; units: counts (Myo ADC units), Hz, fractions.

    ``source_channels`` are 0-based: (3, 7) = channels 4 and 8, i.e. column 0 of
    the drives is the extensor (channel 4) and column 1 the flexor (channel 8).
    ``gain`` is the RMS [counts] of a source's own channel at full drive (before
    signal noise and floor); ``noise_floor`` the RMS [counts] of the amplifier
    noise; ``signal_noise`` the RMS of the signal-dependent noise as a fraction of
    a channel's signal RMS.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    # Upper bounds: generous for any real amplifier, and they keep the stream finite
    # and its per-tick arrays small whatever a browser sends (select_source settings).
    fs_hz: Annotated[float, Field(gt=0, le=20_000, allow_inf_nan=False)] = 200.0
    n_channels: Annotated[int, Field(ge=1, le=64)] = 8
    source_channels: tuple[Annotated[int, Field(ge=0, le=63)], ...] = (3, 7)
    crosstalk: Annotated[float, Field(ge=0, lt=1, allow_inf_nan=False)] = 0.3
    crosstalk_reach: Annotated[int, Field(ge=0, le=64)] = 2
    ring: bool = True
    noise_floor: Annotated[float, Field(ge=0, le=10_000, allow_inf_nan=False)] = 1.5
    signal_noise: Annotated[float, Field(ge=0, le=10, allow_inf_nan=False)] = 0.2
    carrier_band_hz: tuple[
        Annotated[float, Field(allow_inf_nan=False)], Annotated[float, Field(allow_inf_nan=False)]
    ] = (20.0, 450.0)
    gain: Annotated[float, Field(gt=0, le=10_000, allow_inf_nan=False)] = 40.0
    quantize_int8: bool = True

    @model_validator(mode="after")
    def _check(self) -> SyntheticEmgConfig:
        if not self.source_channels:
            raise ValueError("source_channels: need at least one source")
        if len(set(self.source_channels)) != len(self.source_channels):
            raise ValueError("source_channels: channels must be unique")
        bad = [c for c in self.source_channels if not 0 <= c < self.n_channels]
        if bad:
            raise ValueError(
                f"source_channels: {bad[0]} out of range 0..{self.n_channels - 1} (0-based)"
            )
        lo, hi = self.carrier_band_hz
        if not 0 < lo < min(hi, CARRIER_MAX_FRACTION * self.fs_hz):
            raise ValueError(
                f"carrier_band_hz: need 0 < low < min(high, {CARRIER_MAX_FRACTION} fs), "
                f"got ({lo:g}, {hi:g}) at fs = {self.fs_hz:g} Hz"
            )
        return self

    @property
    def n_sources(self) -> int:
        return len(self.source_channels)

    @property
    def effective_carrier_band_hz(self) -> tuple[float, float]:
        lo, hi = self.carrier_band_hz
        return (lo, min(hi, CARRIER_MAX_FRACTION * self.fs_hz))


def crosstalk_matrix(config: SyntheticEmgConfig) -> np.ndarray:
    """M (n_channels, n_sources): weight of source j on channel k."""
    c = config.n_channels
    k = np.arange(c)[:, None]
    src = np.asarray(config.source_channels)[None, :]
    d = np.abs(k - src)
    if config.ring:
        d = np.minimum(d, c - d)
    w = np.where(d <= config.crosstalk_reach, config.crosstalk ** d.astype(float), 0.0)
    return np.where(d == 0, 1.0, w)


def expected_rms(drives: np.ndarray, config: SyntheticEmgConfig) -> np.ndarray:
    """Expected RMS (n, n_channels) [counts] of the unquantised signal for ``drives``."""
    d = np.atleast_2d(np.asarray(drives, dtype=np.float64))
    m2 = crosstalk_matrix(config) ** 2
    var = config.gain**2 * (1 + config.signal_noise**2) * (d * d) @ m2.T
    rms: np.ndarray = np.sqrt(var + config.noise_floor**2)
    return rms


@dataclass(frozen=True, slots=True)
class SynthPlan:
    """What a chunk needs from its config, computed once per stream: the ``config``
    it was made from, ``mix_t`` = M.T (n_sources, n_channels) and ``mix2_t`` = (M * M).T
    (as transposed views of C-ordered arrays, the layouts the per-chunk version
    passed to matmul)."""

    config: SyntheticEmgConfig
    mix_t: np.ndarray
    mix2_t: np.ndarray


def synth_plan(config: SyntheticEmgConfig) -> SynthPlan:
    """The per-config constants of ``synthesize_emg_stream``."""
    mix = crosstalk_matrix(config)
    return SynthPlan(config=config, mix_t=mix.T, mix2_t=(mix * mix).T)


@dataclass(frozen=True, slots=True)
class SynthState:
    """Carrier filter state ``zi`` (n_sections, 2, n_sources) and its ``sos``/``scale``;
    ``plan`` the config's constants (rebuilt when a chunk comes with another config)."""

    sos: np.ndarray
    scale: float
    zi: np.ndarray
    plan: SynthPlan | None = None


def _carrier_filter(config: SyntheticEmgConfig) -> tuple[np.ndarray, float]:
    sos = signal.butter(
        4, config.effective_carrier_band_hz, "bandpass", fs=config.fs_hz, output="sos"
    )
    n = max(4096, int(40 * config.fs_hz / config.effective_carrier_band_hz[0]))
    impulse = np.zeros(n)
    impulse[0] = 1.0
    h = signal.sosfilt(sos, impulse)
    return sos, 1.0 / float(np.sqrt(np.sum(h * h)))  # unit output variance for unit white input


def initial_synth_state(config: SyntheticEmgConfig, rng: np.random.Generator) -> SynthState:
    """Carrier filter warmed up on 1 s (>= 256 samples) of noise, so the first samples
    already have the stationary carrier variance."""
    sos, scale = _carrier_filter(config)
    n_warm = max(256, int(config.fs_hz))
    zi0 = np.zeros((sos.shape[0], 2, config.n_sources))
    _, zi = signal.sosfilt(sos, rng.standard_normal((n_warm, config.n_sources)), axis=0, zi=zi0)
    # C order: the kernels' own layout, so one compiled variant serves every chunk
    state = SynthState(sos=sos, scale=scale, zi=np.ascontiguousarray(zi), plan=synth_plan(config))
    _warm_kernels(state, config)
    return state


def _warm_kernels(state: SynthState, config: SyntheticEmgConfig) -> None:
    """Compile (or load from numba's cache) the kernels for C-ordered chunks now, at a
    source's start, not inside its first live read. Touches no state."""
    ns, nc = config.n_sources, config.n_channels
    d, z = np.zeros((0, ns)), np.zeros((0, ns + 2 * nc))
    carrier_products(d, z, state.sos, state.zi, state.scale, config.gain)
    x = np.zeros((0, nc))
    add_noise_and_quantize(x, x, z, ns, 1.0, 0.0, 0.0, config.quantize_int8, *INT8_RAILS)
    squared_drives(d)


def _checked_drives(
    drives: np.ndarray, config: SyntheticEmgConfig
) -> tuple[np.ndarray, np.ndarray]:
    """``(d, d * d)``, both (n, n_sources) float64, or ValueError naming the problem."""
    d = np.asarray(drives, dtype=np.float64)
    if d.ndim != 2 or d.shape[1] != config.n_sources:
        raise ValueError(f"drives: expected shape (n, {config.n_sources}), got {d.shape}")
    return d, squared_drives(d)


def synthesize_emg_stream(
    drives: np.ndarray,
    config: SyntheticEmgConfig,
    rng: np.random.Generator,
    state: SynthState | None = None,
) -> tuple[np.ndarray, SynthState]:
    """One chunk of synthetic EMG: ``drives`` (n, n_sources) in [0, 1] at ``fs_hz``
    -> ``(samples (n, n_channels) [counts], new_state)``. ``state=None`` starts fresh
    (consuming the warm-up draws from ``rng``).

    Per chunk: one ``rng.standard_normal((n, ns + 2 nc))`` draw (carriers, signal
    noise, floor), the compiled carrier filter and element-wise steps
    (``_synth_kernel``) and two numpy matmuls for the mixing."""
    d, dd = _checked_drives(drives, config)
    if state is None:
        state = initial_synth_state(config, rng)
    n, ns, nc = d.shape[0], config.n_sources, config.n_channels
    if n == 0:
        return np.zeros((0, nc)), state
    plan = state.plan
    if plan is None or plan.config is not config:
        plan = synth_plan(config)
    z = rng.standard_normal((n, ns + 2 * nc))
    x, zi = mix_chunk(d, dd, z, config, state, plan)
    return x, SynthState(sos=state.sos, scale=state.scale, zi=zi, plan=plan)


def mix_chunk(
    d: np.ndarray,
    dd: np.ndarray,
    z: np.ndarray,
    config: SyntheticEmgConfig,
    state: SynthState,
    plan: SynthPlan,
) -> tuple[np.ndarray, np.ndarray]:
    """The arithmetic of one chunk: checked drives ``d`` and ``dd = d * d`` (n, ns), its
    normals ``z`` (n, ns + 2 nc) -> ``(x (n, nc), zi)`` (``state.zi`` is not modified)."""
    ns = config.n_sources
    p, zi = carrier_products(d, z, state.sos, state.zi, state.scale, config.gain)
    # BLAS keeps its own summation order: the mixing stays a matmul (see _synth_kernel)
    x = p @ plan.mix_t
    lo, hi = INT8_RAILS
    add_noise_and_quantize(
        x,
        dd @ plan.mix2_t,
        z,
        ns,
        config.gain,
        config.signal_noise,
        config.noise_floor,
        config.quantize_int8,
        lo,
        hi,
    )
    return x, zi


def synthesize_emg(
    drives: np.ndarray, config: SyntheticEmgConfig, rng: np.random.Generator
) -> np.ndarray:
    """Synthetic raw EMG (n, n_channels) [counts] for ``drives`` (n, n_sources) in
    [0, 1] sampled at ``config.fs_hz``; deterministic for a given ``rng`` state.
    See the module docstring for the amplitude model."""
    x, _ = synthesize_emg_stream(drives, config, rng, None)
    return x
