"""Timing statistics of the loop: fixed-bin histograms, O(1) per sample, no allocation.

Percentiles come from the histogram (bin width 10 µs up to 20 ms, one overflow bin),
so the loop can record every tick for hours at constant memory; the percentile error
is at most one bin width.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class Histogram:
    """Histogram of non-negative durations in seconds with uniform bins.

    ``bin_s`` is the bin width; values >= ``max_s`` go to an overflow bin and are
    reported as ``max_s`` by ``percentile`` (the true maximum is kept separately).
    """

    def __init__(self, bin_s: float = 10e-6, max_s: float = 20e-3) -> None:
        if bin_s <= 0 or max_s <= bin_s:
            raise ValueError(f"Histogram: need 0 < bin_s < max_s, got {bin_s}, {max_s}")
        self.bin_s = float(bin_s)
        self.n_bins = int(np.ceil(max_s / bin_s))
        self.max_s = self.n_bins * self.bin_s
        # A list: the loop adds twice per tick, and a Python int item is cheaper to
        # increment than a numpy one; counts() hands out an int64 array.
        self._counts = [0] * (self.n_bins + 1)
        self.count = 0
        self.total_s = 0.0
        self.peak_s = 0.0

    def add(self, x_s: float) -> None:
        """Record one duration (negative values and NaN are clamped to 0).

        A zero (every lateness and compute time of a loop on a ``FakeClock``) only counts
        in bin 0: adding 0.0 to ``total_s`` or comparing it with ``peak_s`` changes
        nothing. ``tests/runtime/test_stats.py`` holds the one-path version as the
        reference."""
        if x_s > 0.0:
            i = int(x_s / self.bin_s)
            self._counts[i if i < self.n_bins else self.n_bins] += 1
            self.total_s += x_s
            if x_s > self.peak_s:
                self.peak_s = x_s
        else:
            self._counts[0] += 1
        self.count += 1

    def percentile(self, p: float) -> float:
        """Upper edge of the bin holding the ``p``-th percentile (``p`` in [0, 100]), s."""
        if self.count == 0:
            return float("nan")
        rank = int(np.ceil(p / 100.0 * self.count))
        rank = min(max(rank, 1), self.count)
        i = int(np.searchsorted(np.cumsum(self._counts), rank))
        return min((i + 1) * self.bin_s, self.peak_s) if i < self.n_bins else self.peak_s

    def counts(self) -> np.ndarray:
        """A copy of the bin counts (``n_bins`` bins, then the overflow bin)."""
        return np.array(self._counts, dtype=np.int64)

    def mean(self) -> float:
        return self.total_s / self.count if self.count else float("nan")

    def reset(self) -> None:
        self._counts = [0] * (self.n_bins + 1)
        self.count = 0
        self.total_s = 0.0
        self.peak_s = 0.0


def percentile_of_counts(counts: np.ndarray, p: float, bin_s: float) -> float:
    """Upper edge of the bin holding the ``p``-th percentile of a histogram's ``counts``
    (e.g. the difference of two ``Histogram.counts()`` copies), s; NaN when empty. The
    overflow bin reports its lower edge (its values are unknown)."""
    total = int(counts.sum())
    if total <= 0:
        return float("nan")
    rank = min(max(int(np.ceil(p / 100.0 * total)), 1), total)
    i = int(np.searchsorted(np.cumsum(counts), rank))
    n_bins = counts.size - 1
    return (i + 1) * bin_s if i < n_bins else n_bins * bin_s


@dataclass(frozen=True, slots=True)
class LoopStats:
    """A summary of the loop's timing (all durations in seconds)."""

    ticks: int
    missed_deadlines: int
    overruns: int
    tick_errors: int
    compute_p50_s: float
    compute_p99_s: float
    compute_max_s: float
    lateness_p50_s: float
    lateness_p99_s: float
    lateness_max_s: float

    def as_dict(self) -> dict[str, float | int]:
        return {name: getattr(self, name) for name in self.__slots__}
