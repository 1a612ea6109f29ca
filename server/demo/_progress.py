"""Progress lines of the demo: participant i of N, stage, block, trial, ETA.

The ETA adds, per participant not finished, its remaining trainings at the mean
training time seen so far and its remaining trials at the mean wall time per trial
seen so far, divides by the workers that still have a participant to run, and is
shown once both means exist.

A training's own ETA is shown only from its second progress message on, from the
rate measured between the first message and this one: the first evaluation also pays
for compiling the cost kernel (tens of seconds), so an estimate from it alone is
wildly high ("381 min" for a 3-minute training). Until then the line says
"ETA after the next report".
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

from ._config import ParticipantSpec


def _fmt_s(s: float) -> str:
    s = max(0.0, s)
    return f"{int(s // 60)} min {int(s % 60):02d} s" if s >= 60 else f"{s:.0f} s"


class ProgressPrinter:
    """Turns worker messages into lines (``say``) and keeps the counts for the ETA."""

    def __init__(
        self,
        specs: Sequence[ParticipantSpec],
        trials_per_participant: int,
        workers: int,
        say: Callable[[str], None],
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.number = {s.code: s.number for s in specs}
        self.n = len(specs)
        self.trials_per = trials_per_participant
        self.workers = max(1, min(workers, len(specs)))
        self.say = say
        self.clock = clock
        self.t0 = clock()
        self.trials: dict[str, int] = {s.code: 0 for s in specs}
        self.trainings: dict[str, int] = {s.code: 0 for s in specs}
        self.done: set[str] = set()
        self.train_s: list[float] = []
        self.trial_wall_s = 0.0
        self.n_trials_timed = 0
        self._last_trial_t: dict[str, float] = {}
        self._train_t0: dict[str, float] = {}
        self._train_first: dict[tuple[str, str], tuple[float, int]] = {}

    def eta_s(self) -> float | None:
        if not self.train_s or not self.n_trials_timed:
            return None
        per_train = sum(self.train_s) / len(self.train_s)
        per_trial = self.trial_wall_s / self.n_trials_timed
        left = 0.0
        open_ = [c for c in self.trials if c not in self.done]
        for code in open_:
            left += (2 - self.trainings[code]) * per_train
            left += max(0, self.trials_per - self.trials[code]) * per_trial
        # One participant runs on one worker: the last ones cannot use them all.
        return left / max(1, min(self.workers, len(open_)))

    def training_eta_s(
        self, code: str, method: str, evaluations: Any, max_evaluations: Any, now: float
    ) -> float | None:
        """Seconds left of a training at the rate measured since its first progress
        message [evaluations / s of this printer's clock]; None until a rate exists."""
        if not isinstance(evaluations, int) or not isinstance(max_evaluations, int):
            return None  # e.g. B's fitting, which counts no evaluations
        t_first, ev_first = self._train_first.setdefault((code, method), (now, evaluations))
        if evaluations <= ev_first or now <= t_first:
            return None
        rate = (evaluations - ev_first) / (now - t_first)
        return max(0, max_evaluations - evaluations) / rate

    def _who(self, code: str) -> str:
        return f"participant {self.number.get(code, '?')} of {self.n} ({code})"

    def __call__(self, msg: dict[str, Any]) -> None:
        kind, code = msg.get("kind"), str(msg.get("code", ""))
        now = self.clock()
        if kind == "stage":
            stage = str(msg["stage"])
            if stage.startswith("training") and self.trainings.get(code, 0) < 2:
                self._train_t0.setdefault(code, now)
            self.say(f"{self._who(code)}: {stage}")
        elif kind == "session":
            # Set, not added: a participant rerun after its worker died reports again.
            self.trials[code] = int(msg.get("trials_done") or 0)
            verb = "continuing" if msg.get("resumed") else "created"
            if msg.get("finished"):
                verb = "already finished"
            self.say(f"{self._who(code)}: session {msg['session_id']} {verb}")
        elif kind == "training":
            ev, mx = msg.get("evaluations"), msg.get("max_evaluations")
            eta = self.training_eta_s(code, str(msg.get("method")), ev, mx, now)
            self.say(
                f"{self._who(code)}: training {msg.get('method')} {ev}/{mx},"
                f" best cost {msg.get('best_cost', float('nan')):.4g} rad,"
                + (" ETA after the next report" if eta is None else f" ETA {_fmt_s(eta)}")
            )
        elif kind == "trained":  # trained ahead of the session (``train_participant``)
            if code in self._train_t0:
                self._train_done(code, now)
            self.trainings[code] = 2
            self.say(f"{self._who(code)}: models ready")
        elif kind == "block":
            if code in self._train_t0:  # the trainings are over
                self._train_done(code, now)
            self.trainings[code] = 2
            self._last_trial_t[code] = now
            self.say(f"{self._who(code)}: block {msg['block']!r} ({msg['trials']} trials)")
        elif kind == "trial":
            self.trials[code] += 1
            last = self._last_trial_t.get(code)
            if last is not None:
                self.trial_wall_s += now - last
                self.n_trials_timed += 1
            self._last_trial_t[code] = now
            eta = self.eta_s()
            eta_txt = "" if eta is None else f", ETA {_fmt_s(eta)}"
            self.say(
                f"{self._who(code)}: block {msg.get('block_index')} trial"
                f" {(msg.get('trial_index') or 0) + 1}/{msg.get('trials_in_block')}"
                f" {msg.get('outcome')} ({float(msg.get('elapsed_s') or 0.0):.1f} s)"
                f" [elapsed {_fmt_s(now - self.t0)}{eta_txt}]"
            )
        elif kind == "participant_done":
            self.done.add(code)
            o = msg.get("outcome", {})
            self.say(
                f"{self._who(code)} done: {o.get('successes')}/{o.get('trials')} successful"
                f" trials, {_fmt_s(float(o.get('timings_s', {}).get('total', 0.0)))}"
                f" ({len(self.done)} of {self.n} participants done)"
            )

    def _train_done(self, code: str, now: float) -> None:
        t0 = self._train_t0.pop(code)
        # The trainings ran back to back: counted as two of equal length.
        self.train_s += [(now - t0) / 2.0] * 2
