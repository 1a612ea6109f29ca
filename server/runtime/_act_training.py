"""Training of method M or B in a worker thread, with live progress.

The dataset comes from ``dataset_builder(session)`` (the training loader reads the
session's stored acquisition: ``emg``, ``rms``, ``features``, ``cue`` streams and the
``rep_*`` events; see ``_streams``). The loop only drains the job's progress deque
(at most ``PROGRESS_HZ``) and, when the job ends, stores the model (off-loop) and
makes it available to the blocks. The trainer's model JSON may carry
``training_max_abs_tau_f_nm`` (the maximum |tau_f| of its training simulation), which
sets the force-field magnitude of that method's blocks.
"""

from __future__ import annotations

import logging
import math
import re
from collections.abc import Callable
from typing import Any

from server.runtime._activity import Activity, CommandRefusedError, TickContext
from server.runtime._session import LiveSession
from server.runtime._worker import TrainingJob
from server.runtime.ports import Trainer
from server.storage import Model

PROGRESS_HZ = 4.0
_log = logging.getLogger(__name__)

DatasetBuilder = Callable[[LiveSession], Any]


def _finite_dict(obj: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = _finite(obj)
    return out


def _finite(obj: Any) -> Any:
    """``obj`` with non-finite floats replaced by None (strict JSON in storage)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj


class _Rate:
    """Evaluations per second measured from the reports (first to last)."""

    def __init__(self) -> None:
        self._first: tuple[float, int] | None = None
        self._last: tuple[float, int] | None = None

    def add(self, t_s: float, evaluations: object) -> None:
        if not isinstance(evaluations, int):
            return
        if self._first is None:
            self._first = (t_s, evaluations)
        self._last = (t_s, evaluations)

    def per_s(self) -> float | None:
        if self._first is None or self._last is None or self._last[0] <= self._first[0]:
            return None
        return (self._last[1] - self._first[1]) / (self._last[0] - self._first[0])


def _clinician_error(error: str | None) -> str | None:
    """A trainer's error for the clinician: no exception class, no server path."""
    if error is None:
        return None
    text = error.split(": ", 1)[1] if re.match(r"^[A-Za-z_]+Error: ", error) else error
    text = re.sub(r"(?:/[^\s:,;'\"]+)+", "the session data", text)
    return text.replace("the session data: the session data", "the session data")


def _get(doc: Any, *keys: str) -> Any:
    for k in keys:
        if not isinstance(doc, dict):
            return None
        doc = doc.get(k)
    return doc


def training_result(model: Any, duration_s: float, last: dict[str, Any]) -> dict[str, Any]:
    """What the clinician sees after a training: the validation RMSE of q_f against the
    trivial predictor's (the training-mean angle; a model that does not beat it has
    learnt nothing), the evaluations done and the duration."""
    val = _get(model, "evaluation", "validation", "rmse_q_f_rad")
    trivial = _get(model, "evaluation", "trivial", "validation", "rmse_rad")
    out: dict[str, Any] = {
        "duration_s": duration_s,
        "evaluations": last.get("evaluations"),
        "validation_rmse_q_f_rad": val,
        "train_rmse_q_f_rad": _get(model, "evaluation", "train", "rmse_q_f_rad"),
        "trivial_validation_rmse_rad": trivial,
    }
    if isinstance(val, int | float) and isinstance(trivial, int | float) and trivial > 0:
        out["better_than_trivial"] = bool(val < trivial)
        out["rmse_ratio_to_trivial"] = float(val / trivial)
    return _finite_dict(out)


class Training(Activity):
    phase = "training"

    def __init__(
        self,
        step_index: int | None,
        method: str,
        trainer: Trainer,
        dataset: Any,
        *,
        inline: bool = False,
    ) -> None:
        super().__init__()
        self.step_index = step_index
        self.method = method
        self.job = TrainingJob(trainer, method, dataset)
        self._inline = inline
        self._next_progress = 0.0
        self._last: dict[str, Any] = {}
        self._t0 = 0.0
        self._rate = _Rate()

    def start(self, t_s: float, session: LiveSession) -> None:
        self._t0 = t_s
        session.emit("training_start", t_s, {"method": self.method})
        session.set_progress("training", {"method": self.method, "state": "running"})
        self.job.start(inline=self._inline)

    def on_tick(self, ctx: TickContext) -> None:
        s, t = ctx.session, ctx.t_s
        while self.job.progress:
            self._last = self.job.progress.popleft()
            self._rate.add(t, self._last.get("evaluations"))
        if t >= self._next_progress:
            self._next_progress = t + 1.0 / PROGRESS_HZ
            s.set_progress("training", self._progress(t))
        if self.job.done:
            self._finish(t, s)

    def _progress(self, t: float) -> dict[str, Any]:
        """Honest progress: the elapsed time from the start (also before the trainer's
        first report), evaluations per second as measured here and the ETA from that
        rate; a trainer without counted evaluations (B fits in one go: "0 / 1") shows
        as running with its elapsed time only."""
        last = dict(self._last)
        max_ev = last.get("max_evaluations")
        info: dict[str, Any] = {
            **last,
            "method": self.method,
            "state": "running",
            "elapsed_s": t - self._t0,
            "stage": "evaluating" if last else "preparing the training data",
        }
        if not isinstance(max_ev, int) or max_ev <= 1:  # no counted evaluations
            info.update(max_evaluations=None, evaluations=None, eta_s=None, stage="fitting")
            return _finite_dict(info)
        rate = self._rate.per_s()
        info["evaluations_per_s"] = rate
        if rate is not None and rate > 0:
            info["eta_s"] = max(0.0, (max_ev - int(last.get("evaluations") or 0)) / rate)
        return _finite_dict(info)

    def _finish(self, t_s: float, session: LiveSession) -> None:
        out = self.job.outcome
        assert out is not None
        self.done = True
        if out.model is None:
            self.outcome = "aborted" if out.cancelled else "failed"
            if out.error is not None:  # the full text (paths, exception) for the developer
                _log.warning("training %s failed: %s", self.method, out.error)
            error = _clinician_error(out.error)
            session.emit(
                "training_failed" if not out.cancelled else "training_aborted",
                t_s,
                {"method": self.method, "error": error},
            )
            session.set_progress(
                "training", {"method": self.method, "state": self.outcome, "error": error}
            )
            return
        model = out.model
        try:
            session.writer.append_model(
                Model(
                    kind=self.method,  # type: ignore[arg-type]
                    parameters=model,
                    name=f"{self.method}-{session.session_id}",
                    info=_finite({"duration_s": out.duration_s, "progress": self._last}),
                    t_s=t_s,
                ),
                wait=False,
            )
        except Exception as exc:
            session.faults.record("storage", t_s, f"model not stored: {exc}")
        session.models[self.method] = model
        tau = model.get("training_max_abs_tau_f_nm") if isinstance(model, dict) else None
        if isinstance(tau, int | float) and tau > 0:
            session.tau_f_max_nm[self.method] = float(tau)
        result = training_result(model, out.duration_s, self._last)
        # the tracking figure, rendered by the web server on request (api/_routes_figures)
        result["tracking_figure"] = f"/api/sessions/{session.session_id}/training/{self.method}.png"
        session.results[f"training-{self.method}"] = {"title": f"Training {self.method}", **result}
        session.emit(
            "training_done",
            t_s,
            {"method": self.method, "duration_s": out.duration_s, "result": result},
        )
        session.set_progress(
            "training", _finite({**self._last, "method": self.method, "state": "done", **result})
        )
        self.outcome = "completed"

    def abort(self, t_s: float, session: LiveSession) -> None:
        # Cooperative: the job stops at its next progress callback; its result, if any,
        # is discarded. The thread is a daemon, so a trainer that never reports cannot
        # keep the server alive.
        self.job.cancel()
        self.done, self.outcome = True, "aborted"
        session.emit("training_aborted", t_s, {"method": self.method})
        session.set_progress("training", {"method": self.method, "state": "aborted"})

    def pause(self, t_s: float, session: LiveSession, reason: str = "clinician") -> None:
        raise CommandRefusedError("training cannot be paused; abort it instead")
