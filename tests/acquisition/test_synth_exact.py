"""The compiled synthesiser gives bit for bit the samples of the numpy version.

``_reference_stream`` is ``synthesize_emg_stream`` as it was before the compiled
kernels (commit 1753aa1, server/acquisition/_synth_model.py), kept verbatim as
the reference: same random draws, same filter, same matmuls, same quantisation.
Equality is of the bytes (signed zeros included), over long streams cut into
the engine's small chunks and into large ones, on several configs.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from server.acquisition import (
    SyntheticEmgConfig,
    SynthState,
    crosstalk_matrix,
    synthesize_emg_stream,
)
from server.acquisition._synth_model import INT8_RAILS, initial_synth_state


def _reference_stream(
    drives: np.ndarray,
    config: SyntheticEmgConfig,
    rng: np.random.Generator,
    state: SynthState,
) -> tuple[np.ndarray, SynthState]:
    d = np.asarray(drives, dtype=np.float64)
    if d.ndim != 2 or d.shape[1] != config.n_sources:
        raise ValueError(f"drives: expected shape (n, {config.n_sources}), got {d.shape}")
    if not np.isfinite(d).all() or (d < 0).any() or (d > 1).any():
        raise ValueError("drives: values must be finite and in [0, 1]")
    n, ns, nc = d.shape[0], config.n_sources, config.n_channels
    if n == 0:
        return np.zeros((0, nc)), state
    z = rng.standard_normal((n, ns + 2 * nc))
    carrier, zi = signal.sosfilt(state.sos, z[:, :ns], axis=0, zi=state.zi)
    carrier *= state.scale
    mix = crosstalk_matrix(config)
    x = (config.gain * d * carrier) @ mix.T
    envelope = config.gain * np.sqrt((d * d) @ (mix * mix).T)
    x += config.signal_noise * envelope * z[:, ns : ns + nc]
    x += config.noise_floor * z[:, ns + nc :]
    if config.quantize_int8:
        x = np.clip(np.rint(x), *INT8_RAILS)
    return x, SynthState(sos=state.sos, scale=state.scale, zi=zi)


def _drives(rng: np.random.Generator, n: int, ns: int) -> np.ndarray:
    """Random drives with runs of exact 0 and 1 (rest, full drive) and tiny values."""
    d = rng.uniform(0.0, 1.0, size=(n, ns)) ** 2
    d[rng.uniform(size=(n, ns)) < 0.1] = 0.0
    d[rng.uniform(size=(n, ns)) < 0.05] = 1.0
    d[rng.uniform(size=(n, ns)) < 0.02] = 1e-300
    return d


CONFIGS = [
    SyntheticEmgConfig(),  # 200 Hz armband (the participants' model, gain aside)
    SyntheticEmgConfig(gain=37.317, crosstalk=0.3141, noise_floor=1.5, signal_noise=0.2),
    SyntheticEmgConfig(gain=400.0),  # saturates: both rails are hit often
    SyntheticEmgConfig(quantize_int8=False, crosstalk=0.55, crosstalk_reach=4),
    SyntheticEmgConfig(fs_hz=2000.0, n_channels=16, source_channels=(0, 5, 11), ring=False),
    SyntheticEmgConfig(noise_floor=0.0, signal_noise=0.0, crosstalk=0.0),
]


CONFIG_IDS = ["default", "participant-like", "saturating", "raw-wide", "2khz-16ch", "noiseless"]


@pytest.mark.parametrize("config", CONFIGS, ids=CONFIG_IDS)
@pytest.mark.parametrize("chunks", ["engine", "mixed"])
def test_compiled_synthesis_is_bitwise_the_reference(
    config: SyntheticEmgConfig, chunks: str
) -> None:
    seed = 20261223
    sizes_rng = np.random.default_rng(seed)
    if chunks == "engine":  # the virtual participant's reads: packets of 2, 2-4 a tick
        sizes = sizes_rng.choice([0, 2, 4, 1, 3], size=6000, p=[0.05, 0.6, 0.3, 0.03, 0.02])
    else:
        sizes = sizes_rng.integers(0, 700, size=60)
    n = int(sizes.sum())
    d = _drives(np.random.default_rng(seed + 1), n, config.n_sources)
    rng_new, rng_ref = np.random.default_rng(seed + 2), np.random.default_rng(seed + 2)
    s_new = initial_synth_state(config, rng_new)
    s_ref = initial_synth_state(config, rng_ref)
    i = 0
    for k in sizes.tolist():
        x_new, s_new = synthesize_emg_stream(d[i : i + k], config, rng_new, s_new)
        x_ref, s_ref = _reference_stream(d[i : i + k], config, rng_ref, s_ref)
        assert x_new.shape == x_ref.shape and x_new.dtype == x_ref.dtype
        assert x_new.tobytes() == x_ref.tobytes(), f"chunk at sample {i}"
        assert s_new.zi.tobytes() == np.ascontiguousarray(s_ref.zi).tobytes()
        i += k
    assert rng_new.bit_generator.state == rng_ref.bit_generator.state


def test_other_layouts_and_a_fresh_state() -> None:
    # Fortran-ordered and strided drives, and state=None (the warm-up draws).
    config = CONFIGS[1]
    d = _drives(np.random.default_rng(5), 4000, 2)
    rng_new, rng_ref = np.random.default_rng(9), np.random.default_rng(9)
    x_new, s_new = synthesize_emg_stream(np.asfortranarray(d), config, rng_new, None)
    x_ref, s_ref = _reference_stream(
        np.asfortranarray(d), config, rng_ref, initial_synth_state(config, rng_ref)
    )
    assert x_new.tobytes() == x_ref.tobytes()
    for i in range(0, 600, 3):
        part = d[::-2][i : i + 3]  # negative strides
        x_new, s_new = synthesize_emg_stream(part, config, rng_new, s_new)
        x_ref, s_ref = _reference_stream(part, config, rng_ref, s_ref)
        assert x_new.tobytes() == x_ref.tobytes()


def test_a_state_from_another_config_is_replanned() -> None:
    # The state keeps the config's constants; a chunk with another config recomputes them.
    a, b = CONFIGS[0], SyntheticEmgConfig(crosstalk=0.6)
    d = _drives(np.random.default_rng(2), 200, 2)
    rng_new, rng_ref = np.random.default_rng(3), np.random.default_rng(3)
    s_new = initial_synth_state(a, rng_new)
    s_ref = initial_synth_state(a, rng_ref)
    x_new, _ = synthesize_emg_stream(d, b, rng_new, s_new)
    x_ref, _ = _reference_stream(d, b, rng_ref, s_ref)
    assert x_new.tobytes() == x_ref.tobytes()


def test_bad_values_are_refused_before_any_draw() -> None:
    config = CONFIGS[0]
    rng = np.random.default_rng(0)
    state = initial_synth_state(config, rng)
    before = rng.bit_generator.state
    for bad in (np.nan, np.inf, -np.inf, -1e-12, 1.0 + 1e-12):
        d = np.full((3, 2), 0.5)
        d[1, 1] = bad
        with pytest.raises(ValueError, match=r"drives: values must be finite and in \[0, 1\]"):
            synthesize_emg_stream(d, config, rng, state)
    assert rng.bit_generator.state == before
