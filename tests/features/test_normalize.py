"""Normalisation by the training maximum, floor and clip; channel selection."""

from __future__ import annotations

import json

import numpy as np
import pytest

from server.features import (
    DEFAULT_FLOOR,
    FeatureInputError,
    Normalizer,
    channels_from_one_based,
    select_channels,
)


def test_fit_takes_per_channel_maximum_and_apply_clips() -> None:
    train = np.array([[1.0, 10.0], [4.0, 2.0], [2.0, 5.0]])
    norm = Normalizer.fit(train)
    assert norm.max_per_channel == (4.0, 10.0)
    assert norm.floor == DEFAULT_FLOOR == 0.005
    out = norm.apply(np.array([[2.0, 10.0], [8.0, 0.0], [0.001, 1.0]]))
    np.testing.assert_allclose(out, [[0.5, 1.0], [1.0, 0.005], [0.005, 0.1]])
    assert out.min() >= norm.floor and out.max() <= 1.0
    # training data maps into (0, 1] with its maximum at exactly 1
    np.testing.assert_allclose(norm.apply(train).max(axis=0), 1.0)


def test_json_round_trip() -> None:
    norm = Normalizer.fit(np.array([[0.3, 7.0, 1.25]]), floor=0.01, channel_names=["a", "b", "c"])
    text = norm.to_json()
    assert json.loads(text)["floor"] == 0.01
    back = Normalizer.from_json(text)
    assert back == norm
    x = np.array([[0.1, 3.0, 2.0]])
    np.testing.assert_array_equal(back.apply(x), norm.apply(x))


def test_bad_input() -> None:
    with pytest.raises(FeatureInputError, match="ch2"):
        Normalizer.fit(np.array([[1.0, 0.0], [2.0, 0.0]]))
    with pytest.raises(FeatureInputError, match="shape"):
        Normalizer.fit(np.zeros((0, 2)))
    with pytest.raises(FeatureInputError, match="floor"):
        Normalizer.fit(np.ones((2, 2)), floor=0.0)
    norm = Normalizer.fit(np.ones((2, 2)))
    with pytest.raises(FeatureInputError, match="2 channels"):
        norm.apply(np.ones((1, 3)))
    with pytest.raises(FeatureInputError, match="non-finite"):
        norm.apply(np.array([[np.nan, 1.0]]))
    with pytest.raises(FeatureInputError, match="normalizer JSON"):
        Normalizer.from_json('{"max_per_channel": [-1.0]}')


def test_channel_selection() -> None:
    # DESIGN §3.1: channels 4 and 8 (1-based) feed the two MTUs in the paper's protocol.
    assert channels_from_one_based((4, 8)) == (3, 7)
    rows = np.arange(16.0).reshape(2, 8)
    np.testing.assert_array_equal(select_channels(rows, (3, 7)), [[3.0, 7.0], [11.0, 15.0]])
    norm = Normalizer.fit(rows + 1, channel_names=[f"ch{i + 1}" for i in range(8)])
    sub = norm.select((3, 7))
    assert sub.max_per_channel == (12.0, 16.0) and sub.channel_names == ("ch4", "ch8")
    with pytest.raises(FeatureInputError, match=r"not in 1\.\.8"):
        channels_from_one_based((0, 8))
    with pytest.raises(FeatureInputError, match="duplicate"):
        select_channels(rows, (1, 1))
    with pytest.raises(FeatureInputError, match="out of range"):
        select_channels(rows, (8,))


def _reference_apply(nm: Normalizer, rows: np.ndarray) -> np.ndarray:
    """``Normalizer.apply`` before its compiled path (commit 1753aa1), kept as the reference."""
    r = np.asarray(rows, dtype=np.float64)
    if r.shape[-1] != nm.n_channels:
        raise FeatureInputError(f"rows: expected {nm.n_channels} channels, got shape {r.shape}")
    if not np.isfinite(r).all():
        raise FeatureInputError("rows: contain non-finite values")
    return np.clip(r / np.asarray(nm.max_per_channel), nm.floor, 1.0)


def test_apply_is_bitwise_the_numpy_version() -> None:
    rng = np.random.default_rng(11)
    nm = Normalizer(max_per_channel=tuple(rng.uniform(1e-3, 80.0, 8)), floor=0.0123)
    tiny = Normalizer(max_per_channel=(1e-300, 5e-324), floor=0.5)
    rows = rng.uniform(-5.0, 120.0, size=(3000, 8)) * rng.choice([1e-6, 1.0, 1e3], (3000, 8))
    rows[rng.uniform(size=rows.shape) < 0.05] = 0.0
    rows[rng.uniform(size=rows.shape) < 0.02] = -0.0
    cases = [
        (nm, rows),
        (nm, rows[7]),  # one row (c,)
        (nm, rows[:0]),  # no row
        (nm, np.asfortranarray(rows[:50])),
        (nm, rows[::3, :]),  # strided
        (nm, rows.astype(np.float32)),
        (nm, np.rint(rows).astype(np.int64)),
        (nm, rows[:12].reshape(3, 4, 8)),
        (tiny, np.array([[1e300, 1.0], [1e-10, 0.0]])),  # overflow to inf: clipped to 1
    ]
    for n, r in cases:
        out = n.apply(r)
        with np.errstate(over="ignore"):  # numpy warns of the overflow; the kernel does not
            ref = _reference_apply(n, r)
        assert out.shape == ref.shape and out.dtype == ref.dtype
        assert out.tobytes() == ref.tobytes()
    for bad in (np.nan, np.inf, -np.inf):
        r = rows[:4].copy()
        r[2, 5] = bad
        with pytest.raises(FeatureInputError, match="non-finite"):
            nm.apply(r)
        with pytest.raises(FeatureInputError, match="non-finite"):
            nm.apply(r[2])
