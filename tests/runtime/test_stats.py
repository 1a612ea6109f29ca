"""Histogram percentiles against numpy's on the same data."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from server.runtime._stats import Histogram


@settings(deadline=None, max_examples=80)
@given(
    st.lists(st.floats(min_value=0.0, max_value=0.019, allow_nan=False), min_size=1, max_size=300),
    st.sampled_from([50.0, 90.0, 99.0, 100.0]),
)
def test_percentile_within_one_bin_of_numpy(values: list[float], p: float) -> None:
    h = Histogram(bin_s=10e-6, max_s=20e-3)
    for v in values:
        h.add(v)
    ref = float(np.percentile(values, p, method="inverted_cdf"))
    # The histogram reports the upper edge of the bin holding the rank: >= ref, < ref + bin.
    got = h.percentile(p)
    assert ref - 1e-12 <= got <= ref + 10e-6 + 1e-12
    assert h.peak_s == max(values)
    assert h.count == len(values)


def test_overflow_reports_true_peak() -> None:
    h = Histogram(bin_s=1e-3, max_s=5e-3)
    for v in (1e-3, 2e-3, 0.5):
        h.add(v)
    assert h.percentile(100) == 0.5
    assert h.percentile(50) == 3e-3  # upper edge of the bin [2, 3) ms


def _add_reference(h: Histogram, x_s: float) -> None:
    """Histogram.add before its zero fast path (one path for every value)."""
    x = x_s if x_s > 0.0 else 0.0
    i = int(x / h.bin_s)
    h._counts[i if i < h.n_bins else h.n_bins] += 1
    h.count += 1
    h.total_s += x
    if x > h.peak_s:
        h.peak_s = x


@settings(deadline=None, max_examples=80)
@given(
    st.lists(
        st.one_of(
            st.just(0.0),
            st.just(-0.0),
            st.just(float("nan")),
            st.floats(min_value=-1e-3, max_value=0.05, allow_nan=False),
        ),
        min_size=1,
        max_size=200,
    )
)
def test_add_equals_the_one_path_reference(values: list[float]) -> None:
    h, ref = Histogram(), Histogram()
    for v in values:
        h.add(v)
        _add_reference(ref, v)
    assert np.array_equal(h.counts(), ref.counts())
    assert (h.count, h.total_s, h.peak_s) == (ref.count, ref.total_s, ref.peak_s)
    assert str(h.total_s) == str(ref.total_s)  # -0.0 / 0.0 alike
