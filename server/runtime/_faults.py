"""Fault accounting: every fault is counted; reports are rate-limited per kind.

A fault that repeats every tick (a controller raising at 1 kHz) must not flood
storage or the clinician's event list: the first occurrence of a kind is reported
at once, later ones at most once per ``min_interval_s`` with the count since the
last report. Counters are exact.

For a person reading the event log, faults are collapsed by kind (``summary``: one
row per kind with its count, first and last time and a one-line explanation,
``EXPLANATIONS``) instead of one row per report.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

# What each fault kind means, in one line for the clinician's event log.
EXPLANATIONS: dict[str, str] = {
    "catchup_limited": (
        "The loop fell more than 100 ms behind (the machine was busy); it skipped ahead"
        " and the skipped time was not simulated."
    ),
    "tick": "A loop tick raised an error; the loop went on with the next tick.",
    "source": "The EMG source raised an error while it was read; reading goes on.",
    "source_stalled": "No EMG samples arrived for longer than the stall timeout.",
    "features": "The EMG features of a tick could not be normalised.",
    "controller": "The controller raised; the cursor held its last position for that step.",
    "activity": "The running step raised an error during a tick; it goes on.",
    "storage": "Data could not be written to the session database (disk full or closed?).",
    "storage_queue_full": "The storage writer fell behind; a batch of samples was dropped.",
    "engine_process": "The engine process stopped; restart it from the dashboard.",
}
_UNKNOWN = "An unexpected fault; see the server log."


def explain(kind: str) -> str:
    """The one-line explanation of a fault kind."""
    return EXPLANATIONS.get(kind, _UNKNOWN)


@dataclass(slots=True)
class _KindState:
    count: int = 0
    unreported: int = 0
    last_report_s: float = -1e18
    last_message: str = ""
    first_t_s: float | None = None
    last_t_s: float | None = None


@dataclass(slots=True)
class FaultLog:
    """Counts faults by kind and calls ``report(event_dict)`` rate-limited.

    ``report`` receives ``{"kind": "fault", "fault": kind, "t_s", "message",
    "count", "since_last"}`` and must be cheap and non-blocking (the engine enqueues
    it for storage and the publisher).
    """

    report: Callable[[dict[str, Any]], None]
    min_interval_s: float = 1.0
    _kinds: dict[str, _KindState] = field(default_factory=dict)

    def record(self, kind: str, t_s: float, message: str, **extra: Any) -> None:
        st = self._kinds.get(kind)
        if st is None:
            st = self._kinds[kind] = _KindState()
        st.count += 1
        st.unreported += 1
        st.last_message = message
        if st.first_t_s is None:
            st.first_t_s = t_s
        st.last_t_s = t_s
        if t_s - st.last_report_s >= self.min_interval_s:
            self._emit(kind, st, t_s, extra)

    def flush(self, t_s: float) -> None:
        """Report the kinds with unreported occurrences (e.g. at the end of a block)."""
        for kind, st in self._kinds.items():
            if st.unreported:
                self._emit(kind, st, t_s, {})

    def _emit(self, kind: str, st: _KindState, t_s: float, extra: dict[str, Any]) -> None:
        event = {
            "kind": "fault",
            "fault": kind,
            "t_s": t_s,
            "message": st.last_message,
            "count": st.count,
            "since_last": st.unreported,
            "first_t_s": st.first_t_s,
            "last_t_s": st.last_t_s,
            "explanation": explain(kind),
            **extra,
        }
        st.unreported = 0
        st.last_report_s = t_s
        self.report(event)

    def counts(self) -> dict[str, int]:
        return {k: st.count for k, st in self._kinds.items()}

    def summary(self) -> list[dict[str, Any]]:
        """One row per fault kind, by first occurrence: ``fault, count, first_t_s,
        last_t_s, message`` (the last one) and ``explanation``."""
        rows = [
            {
                "fault": k,
                "count": st.count,
                "first_t_s": st.first_t_s,
                "last_t_s": st.last_t_s,
                "message": st.last_message,
                "explanation": explain(k),
            }
            for k, st in self._kinds.items()
        ]
        return sorted(rows, key=lambda r: (r["first_t_s"] is None, r["first_t_s"] or 0.0))
