"""Garbage-collector pauses: measured, and kept short.

A full (generation 2) collection walks every tracked object of the process while
holding the GIL: with numpy, scipy, pinocchio and the web stack imported that is
tens of milliseconds (measured: 67 ms), long enough to miss a deadline. After the
imports and at each session start the engine calls ``gc.freeze()``, which moves
every existing object to the permanent generation, so later full collections only
walk what was allocated since. ``GcMonitor`` records every pause (per generation)
so the benchmark and the dashboard can show them.
"""

from __future__ import annotations

import gc
import time
from typing import Any

from server.runtime._payload_health import GcPauses
from server.runtime._stats import Histogram


class GcMonitor:
    """Histogram of collector pauses per generation while installed."""

    def __init__(self) -> None:
        self.pauses = {g: Histogram(bin_s=50e-6, max_s=0.2) for g in (0, 1, 2)}
        self._t0 = 0.0
        self._installed = False

    def _callback(self, phase: str, info: dict[str, Any]) -> None:
        if phase == "start":
            self._t0 = time.perf_counter()
        else:
            h = self.pauses.get(int(info.get("generation", 2)))
            if h is not None:
                h.add(time.perf_counter() - self._t0)

    def install(self) -> None:
        if not self._installed:
            gc.callbacks.append(self._callback)
            self._installed = True

    def remove(self) -> None:
        if self._installed:
            gc.callbacks.remove(self._callback)
            self._installed = False

    def summary(self) -> dict[str, GcPauses]:
        """Pauses per generation that paused at all ("gen0" ..), in milliseconds."""
        return {
            f"gen{g}": GcPauses(count=h.count, max_ms=h.peak_s * 1e3, p99_ms=h.percentile(99) * 1e3)
            for g, h in self.pauses.items()
            if h.count
        }

    def reset(self) -> None:
        for h in self.pauses.values():
            h.reset()


def freeze() -> None:
    """Collect once, then move every surviving object to the permanent generation."""
    gc.collect()
    gc.freeze()
