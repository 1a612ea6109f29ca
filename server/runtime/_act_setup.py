"""Activities before the data collection: the signal check and the calibration.

Signal check: for ``duration_s`` the clinician sees the live RMS per channel with
flags (``no_signal``: nothing arrived for the stall timeout; ``flat``: RMS below
``flat_rms``; ``saturated`` / ``nan``: the quality stage counted such samples during
the check). Calibration: for each contraction of the protocol a rest of ``rest_s``
then the contraction for ``contraction_s``; each channel's maximum raw RMS over the
contraction periods gives the ``Normalizer`` (stored with the ``calibration_done``
event, so a reopened session finds it). Pausing restarts the current contraction;
``redo`` repeats the last finished one (its rows are discarded).

A stalled source (no samples for the watchdog's timeout) holds the rest. A contraction
under way is judged by its samples, not by when they arrive: samples that come late but
whole (a starved reader thread, a bursty network stream) complete it as if on time, and
it ends only once they have come. More samples lost in it than the stall timeout's worth
(the quality stage's dropout counts) restart it (``contraction_aborted``, reason
"source_stalled"), so its maxima are never taken over a gap; so does a stall that
outlasts a whole contraction, at once: the participant is not kept contracting.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from server.features import Normalizer
from server.runtime._activity import Activity, CommandRefusedError, Screen, TickContext
from server.runtime._session import LiveSession

PROGRESS_PERIOD_S = 0.25


def _lost(session: LiveSession) -> int:
    """Samples the quality stage found missing so far (filled or not); 0 without a source."""
    fe = session.frontend
    if fe is None:
        return 0
    rep = fe.quality.report
    return int(rep.n_filled + rep.n_unfilled)


def _quality_counts(session: LiveSession) -> tuple[np.ndarray, np.ndarray]:
    rep = session.frontend.quality.report
    return np.asarray(rep.n_saturated), np.asarray(rep.n_nan)


class SignalCheck(Activity):
    phase = "signal_check"

    def __init__(self, step_index: int | None, duration_s: float, flat_rms: float = 0.5) -> None:
        super().__init__()
        self.step_index = step_index
        self.duration_s = float(duration_s)
        self.flat_rms = float(flat_rms)
        self._t0 = 0.0
        self._next_progress = 0.0
        self._sat0 = self._nan0 = np.zeros(0)
        self.flags: list[list[str]] = []

    def start(self, t_s: float, session: LiveSession) -> None:
        if session.frontend is None:
            raise CommandRefusedError("select an EMG source first")
        self._t0 = self._next_progress = t_s
        self._sat0, self._nan0 = _quality_counts(session)
        session.emit("signal_check_start", t_s, {"duration_s": self.duration_s})

    def _flags(self, session: LiveSession, t_s: float) -> list[list[str]]:
        fe = session.frontend
        sat, nan = _quality_counts(session)
        rms = fe.latest_rms
        stalled = fe.watchdog.stalled or fe.arrival_s is None
        out = []
        for i in range(fe.n_channels):
            f = []
            if stalled:
                f.append("no_signal")
            elif rms[i] < self.flat_rms:
                f.append("flat")
            if sat[i] > self._sat0[i]:
                f.append("saturated")
            if nan[i] > self._nan0[i]:
                f.append("nan")
            out.append(f)
        return out

    def on_tick(self, ctx: TickContext) -> None:
        t, s = ctx.t_s, ctx.session
        if t >= self._next_progress:
            self._next_progress = t + PROGRESS_PERIOD_S
            self.flags = self._flags(s, t)
            s.set_progress(
                "signal_check",
                {
                    "rms": [float(v) for v in s.frontend.latest_rms],
                    "flags": self.flags,
                    "remaining_s": max(0.0, self._t0 + self.duration_s - t),
                    "channel_names": list(s.frontend.source.channel_names),
                },
            )
        if t - self._t0 >= self.duration_s - 1e-9:
            self.flags = self._flags(s, t)
            fe = s.frontend
            result = {
                "ok": not any(self.flags),
                # RMS in the source's own units (Myo: counts; keyboard: drive units)
                "rms_per_channel": [float(v) for v in fe.latest_rms],
                "flags_per_channel": [",".join(f) or "ok" for f in self.flags],
                "flat_below_rms": self.flat_rms,
                "no_signal_after_s": float(fe.watchdog.timeout_s),
                "duration_s": self.duration_s,
            }
            s.results["signal_check"] = {"title": "Signal check", **result}
            s.emit(
                "signal_check_done", t, {"flags": self.flags, "ok": result["ok"], "result": result}
            )
            self.done, self.outcome = True, "completed"

    def abort(self, t_s: float, session: LiveSession) -> None:
        # The remaining time is cleared on every screen: the check is over.
        session.set_progress("signal_check", {"remaining_s": None, "state": "aborted"})
        super().abort(t_s, session)

    def frame(self, t_s: float) -> dict[str, Any]:
        return {"instruction": "relax"}


class Calibration(Activity):
    phase = "calibration"

    def __init__(
        self,
        step_index: int | None,
        contractions: tuple[str, ...],
        contraction_s: float,
        rest_s: float,
        floor: float = 0.005,
    ) -> None:
        super().__init__()
        self.step_index = step_index
        self.contractions = tuple(contractions)
        self.contraction_s = float(contraction_s)
        self.rest_s = float(rest_s)
        self.floor = float(floor)
        self.index = 0
        self.contracting = False
        self._t_phase = 0.0
        self._rows: list[list[np.ndarray]] = [[] for _ in self.contractions]
        self._last_row_t = 0.0  # session time of the tick with the newest rows [s]
        self._lost0 = 0  # samples the quality stage had found missing at its start
        self.normalizer: Normalizer | None = None

    def start(self, t_s: float, session: LiveSession) -> None:
        if session.frontend is None:
            raise CommandRefusedError("select an EMG source first")
        self._t_phase = t_s
        session.emit("calibration_start", t_s, {"contractions": list(self.contractions)})
        self._progress(t_s, session)

    def _progress(self, t_s: float, session: LiveSession) -> None:
        name = self.contractions[min(self.index, len(self.contractions) - 1)]
        phase_s = self.contraction_s if self.contracting else self.rest_s
        session.set_progress(
            "calibration",
            {
                "contraction": name,
                "index": min(self.index, len(self.contractions) - 1),
                "number": min(self.index + 1, len(self.contractions)),
                "of": len(self.contractions),
                "count": len(self.contractions),
                "contracting": self.contracting,
                "phase_s": phase_s,
                "remaining_s": phase_s,
                "instruction": name if self.contracting else f"rest, then {name}",
                "t_s": t_s,
            },
        )

    def on_tick(self, ctx: TickContext) -> None:
        if self.paused or self.done:
            return
        t, s = ctx.t_s, ctx.session
        fe = s.frontend
        stalled = fe is not None and fe.watchdog.stalled
        if not self.contracting:
            if stalled:  # the rest is held until samples flow
                self._t_phase = t
            elif t - self._t_phase >= self.rest_s - 1e-9:
                self.contracting, self._t_phase = True, t
                self._last_row_t, self._lost0 = t, _lost(s)
                s.emit("contraction_start", t, {"contraction": self.contractions[self.index]})
                self._progress(t, s)
            return
        if fe is not None and _lost(s) - self._lost0 > fe.watchdog.timeout_s * fe.source.fs_hz:
            # More samples lost in this contraction than the stall timeout's worth (the
            # quality stage fills short dropouts, holding the last value): its maxima
            # would be taken over a gap.
            self._restart(t, s, "source_stalled")
            return
        if ctx.rows_raw.shape[0]:
            self._last_row_t = t
            self._rows[self.index].append(ctx.rows_raw.copy())
        if stalled:
            if t - self._last_row_t > self.contraction_s:
                self._restart(t, s, "source_stalled")  # not kept contracting for long
            return  # the end waits for the rows still to come
        if t - self._t_phase >= self.contraction_s - 1e-9:
            s.emit("contraction_end", t, {"contraction": self.contractions[self.index]})
            self.contracting, self._t_phase = False, t
            self.index += 1
            if self.index == len(self.contractions):
                self._finish(t, s)
            else:
                self._progress(t, s)

    def _restart(self, t_s: float, session: LiveSession, reason: str) -> None:
        """Discard the contraction under way for ``reason``; a rest starts at ``t_s``."""
        self._abort_contraction(t_s, session, {"reason": reason})
        self._progress(t_s, session)
        self._t_phase = t_s

    def _abort_contraction(self, t_s: float, session: LiveSession, detail: dict[str, Any]) -> None:
        """Discard the contraction under way (it starts again after a rest)."""
        self._rows[self.index] = []
        self.contracting = False
        session.emit(
            "contraction_aborted", t_s, {"contraction": self.contractions[self.index], **detail}
        )

    def _finish(self, t_s: float, session: LiveSession) -> None:
        rows = [r for per in self._rows for r in per]
        if not rows:
            session.emit("calibration_failed", t_s, {"reason": "no EMG features recorded"})
            self.done, self.outcome = True, "failed"
            return
        try:
            self.normalizer = Normalizer.fit(np.concatenate(rows, axis=0), floor=self.floor)
        except ValueError as exc:
            session.emit("calibration_failed", t_s, {"reason": str(exc)})
            self.done, self.outcome = True, "failed"
            return
        session.normalizer = self.normalizer
        n = self.normalizer.model_dump(mode="json")
        result = {
            # the maximum raw RMS per channel over the contractions (source units)
            "max_rms_per_channel": n.get("max_per_channel"),
            "floor": n.get("floor"),
            "contractions": len(self.contractions),
        }
        session.results["calibration"] = {"title": "Calibration", **result}
        session.emit("calibration_done", t_s, {"normalizer": n, "result": result})
        self.done, self.outcome = True, "completed"

    def pause(self, t_s: float, session: LiveSession, reason: str = "clinician") -> None:
        if self.contracting:
            self._abort_contraction(t_s, session, {})
        self.paused = True
        session.emit("paused", t_s, {"phase": self.phase, "reason": reason})

    def resume(self, t_s: float, session: LiveSession) -> None:
        if not self.paused:
            raise CommandRefusedError("calibration is not paused")
        self.paused, self._t_phase = False, t_s
        session.emit("resumed", t_s, {"phase": self.phase})
        self._progress(t_s, session)

    def redo(self, t_s: float, session: LiveSession) -> None:
        if self.index == 0 and not self.contracting:
            raise CommandRefusedError("no contraction has finished yet")
        if not self.contracting:
            self.index -= 1
        self._rows[self.index] = []
        self.contracting, self._t_phase = False, t_s
        session.emit("contraction_redo", t_s, {"contraction": self.contractions[self.index]})
        self._progress(t_s, session)

    def screen(self) -> Screen:
        return (None, None, None, self.frame(0.0)["instruction"])

    def frame(self, t_s: float) -> dict[str, Any]:
        if self.index >= len(self.contractions):
            return {"instruction": "relax"}
        name = self.contractions[self.index]
        return {"instruction": name if self.contracting else f"rest, then {name}"}
