"""Training in a worker thread, so the loop keeps its deadlines while M or B trains.

The worker calls ``Trainer.train(method, dataset, progress_cb)``. ``progress_cb``
only appends to a thread-safe deque (the loop drains it and publishes), and raises
``TrainingCancelledError`` once ``cancel()`` was called, which is how an abort stops a
trainer cooperatively (a thread cannot be killed). A trainer that wants process
isolation (no GIL sharing with the loop) can spawn a process inside ``train``; the
port does not change.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

from server.runtime.ports import ProgressCallback, Trainer


class TrainingCancelledError(RuntimeError):
    """Raised from ``progress_cb`` when the training was aborted."""


@dataclass(frozen=True, slots=True)
class TrainingOutcome:
    """The end of a training run: ``model`` on success, else ``error`` (message)."""

    method: str
    model: dict[str, Any] | None
    error: str | None
    cancelled: bool
    duration_s: float


class TrainingJob:
    """One training run of ``method`` on ``dataset`` in a daemon thread."""

    def __init__(self, trainer: Trainer, method: str, dataset: Any) -> None:
        self.method = method
        self._trainer = trainer
        self._dataset = dataset
        self._cancel = threading.Event()
        self.progress: deque[dict[str, Any]] = deque(maxlen=1000)
        self.outcome: TrainingOutcome | None = None
        self._done = threading.Event()
        self._thread = threading.Thread(
            target=self._run, name=f"impedance-train-{method}", daemon=True
        )

    def start(self, inline: bool = False) -> None:
        """Start the thread; ``inline=True`` runs the training in the calling thread
        instead (tests on a fake clock, where a real thread would race the ticks)."""
        if inline:
            self._run()
        else:
            self._thread.start()

    def cancel(self) -> None:
        self._cancel.set()

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def wait(self, timeout_s: float | None = None) -> bool:
        """Block until the job ends (tests and shutdown only; never on the loop)."""
        return self._done.wait(timeout_s)

    def _progress(self, info: dict[str, Any]) -> None:
        if self._cancel.is_set():
            raise TrainingCancelledError(f"training of {self.method} aborted")
        self.progress.append(dict(info))

    def _run(self) -> None:
        t0 = time.monotonic()
        model: dict[str, Any] | None = None
        error: str | None = None
        try:
            model = self._trainer.train(self.method, self._dataset, self._progress)
            if not isinstance(model, dict):
                raise TypeError(f"Trainer.train returned {type(model).__name__}, not a dict")
        except TrainingCancelledError:
            model = None
        except Exception as exc:  # reported to the clinician, never raised into the loop
            model = None
            error = f"{type(exc).__name__}: {exc}"
        cancelled = self._cancel.is_set() and error is None and model is None
        self.outcome = TrainingOutcome(self.method, model, error, cancelled, time.monotonic() - t0)
        self._done.set()


def _train_in_child(trainer: Trainer, method: str, dataset: Any, q: Any) -> None:
    """Child side of ProcessTrainer: progress and the result go back through ``q``."""
    # Started from the engine process, this process inherits its real-time scheduling;
    # CPU-bound training at that priority would starve the web server and the browsers.
    with contextlib.suppress(AttributeError, OSError):
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    try:
        model = trainer.train(method, dataset, lambda info: q.put(("progress", dict(info))))
        q.put(("done", model))
    except Exception as exc:
        q.put(("error", f"{type(exc).__name__}: {exc}"))


class ProcessTrainer:
    """A ``Trainer`` that runs another (picklable) trainer in a spawned process.

    Training M is CPU-bound for tens of seconds; in a thread of the engine's process
    it would take the GIL from the loop. Here the engine only relays progress: the
    worker thread waits on a queue. When ``progress_cb`` raises (the training was
    aborted) the child is terminated. ``dataset`` must be picklable (a path is).
    """

    def __init__(self, trainer: Trainer, *, timeout_s: float = 3600.0) -> None:
        self.trainer = trainer
        self.timeout_s = float(timeout_s)

    def train(self, method: str, dataset: Any, progress_cb: ProgressCallback) -> dict[str, Any]:
        import multiprocessing as mp
        import queue as queue_mod

        ctx = mp.get_context("spawn")
        q = ctx.Queue()
        proc = ctx.Process(
            target=_train_in_child, args=(self.trainer, method, dataset, q), daemon=True
        )
        proc.start()
        t_end = time.monotonic() + self.timeout_s
        try:
            while True:
                try:
                    kind, value = q.get(timeout=0.5)
                except queue_mod.Empty:
                    if not proc.is_alive():
                        raise RuntimeError(f"the training process of {method} died") from None
                    if time.monotonic() > t_end:
                        raise TimeoutError(
                            f"training {method} took over {self.timeout_s} s"
                        ) from None
                    continue
                if kind == "progress":
                    progress_cb(value)  # raises TrainingCancelledError on abort
                elif kind == "done":
                    model: dict[str, Any] = value
                    return model
                else:
                    raise RuntimeError(value)
        finally:
            if proc.is_alive():
                proc.terminate()
            proc.join(5.0)
