"""Reaching trials of one plan segment: controller, plant, force field, task (DESIGN §3.9).

Per 1 ms step: tau_ext from the force field, one controller step, one reaching-task
step, one ``state`` row (``_trial_tick``: the per-step reference; ``_trial_stretch``:
the same steps by compiled stretches, used when the controller has ``run_stretch``).
New normalised feature rows reach the controller before the tick's steps (zero-order
hold).

Trials: ``writer.start_trial`` at trial start (payload: method, condition,
target_rad, target_width_rad, target_index) and ``writer.end_trial`` with the
outcome (success / timeout / aborted); every task event is stored and published.
A controller exception is a "controller" fault: the step holds the last signals.

The participant's screen and the engine agree: a segment's first trial starts only
once the participant's page has said it shows the task (``task_shown``; a virtual
participant, which looks at the screen tuple itself, acknowledges at once and
presses its own Ready after ``VIRTUAL_READ_S`` of reading the instructions).

Pause means pause: the task's clock stops (``_pause_clock``), the force field is off
and the plant is held (the controller is not stepped, so nothing moves on any screen
while the clinician attends to the participant); resume continues the same trial.
The trial row's measures record ``pauses`` and ``paused_s``. ``abort_and_repeat``
(confirmed by the clinician) closes the running trial as "aborted" with reason
"abort_and_repeat" and runs the same trial again as a new attempt.

A source lost while the block runs (the keyboard/mouse page's socket dropped, an
armband out of range: its drives fall back to rest, so the cursor no longer follows
the participant) pauses the block by itself (``paused`` with reason "source_lost"),
and a running trial is closed as "aborted" with reason "source_lost" and repeated:
its reach is no longer the participant's. When the source streams again the block
resumes by itself (``resumed`` by "source"), unless the clinician paused it meanwhile.

The features are normalised by the model's own normaliser when it carries one (the
training maxima), else by the session's calibration (``normalizer_source`` "model" /
"calibration", stored with every ``block_segment_start`` event).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from server.protocol import Channels
from server.runtime._activity import Activity, CommandRefusedError, Screen, TickContext
from server.runtime._intent import IntentControllerLike
from server.runtime._pause_clock import PauseClock
from server.runtime._segment_record import (
    describe_block,
    publish_trial_end,
    publish_trial_start,
    record_segment_end,
    record_segment_start,
    store_block_progress,
    store_trial_end,
    store_trial_start,
)
from server.runtime._session import LiveSession
from server.runtime._trial_rows import HeldSignals
from server.runtime._trial_stretch import StretchController, StretchPlan, stretch_steps
from server.runtime._trial_tick import reference_steps
from server.runtime._trials_frame import trials_frame
from server.task import (
    ReachingConfig,
    ReachingTask,
    Success,
    TaskEvent,
    Timeout,
    TrialsStep,
)

_OUTCOME_EVENTS = (Success, Timeout)
VIRTUAL_READ_S = 1.0  # how long a virtual participant "reads" the instructions [s]


class Trials(Activity):
    def __init__(
        self,
        step: TrialsStep,
        config: ReachingConfig,
        controller: IntentControllerLike,
        *,
        field_vector: np.ndarray | None,
        instructions: str,
        channels: Channels,
        first_pos: int = 0,
        resumed: bool = False,
        normalizer: Any = None,
        normalizer_source: str = "calibration",
    ) -> None:
        super().__init__()
        self.normalizer = normalizer
        # "model" (``normalizer``, the model's own) or "calibration" (the session's)
        self.normalizer_source = normalizer_source
        self.step = step
        self.step_index = step.index
        self.config = config
        self.controller = controller
        self.field_vector = field_vector
        self.instructions = instructions
        # 0-based feature columns of the protocol's [channels] (1-based): u_flex, u_ext
        self._ch_flex, self._ch_ext = channels.flexor - 1, channels.extensor - 1
        self.pos = first_pos  # position within step.target_indices
        self._resumed = resumed
        self.waiting = step.first_of_block and first_pos == 0 and not resumed
        self.task = ReachingTask(config)
        self.sig: Any = HeldSignals(config.start_rad)
        self.u = (math.nan, math.nan)  # the last feature row's (u_flex, u_ext)
        self.tau_ext_nm = 0.0  # the force field's torque at the last step [N m]
        self._trial_t0 = math.nan
        self.results: list[dict[str, Any]] = []
        # The participant's page shows the task (acknowledged); until then no trial starts.
        self.shown = False
        self.task_clock = PauseClock()  # the task's clock excludes the pauses
        self._t_start_s = 0.0
        self.width_rad = 2.0 * config.target_radius_px / config.px_per_rad
        self.row_index: dict[str, int] = {}  # the state rows' columns
        self._paused_by_source = False  # the pause is the source loss's (it ends it)
        # Quiet steps by compiled stretches when the controller can (False: the per-step
        # reference, which gives the same results).
        self.stretches = True
        self._stretcher: StretchController | None = (
            controller if hasattr(controller, "run_stretch") else None  # type: ignore[assignment]
        )
        self.stretch: StretchPlan  # the stretches' watch vector and row template (start)

    @property
    def trial_index(self) -> int:
        return self.step.first_trial + self.pos

    @property
    def awaiting_task_shown(self) -> bool:
        """True while a trial would start but the participant's page has not said it
        shows the task."""
        return not (self.shown or self.waiting or self.done) and self.n_left > 0

    @property
    def n_left(self) -> int:
        return len(self.step.target_indices) - self.pos

    def start(self, t_s: float, session: LiveSession) -> None:
        self.controller.reset(self.config.start_rad)
        self._t_start_s = t_s
        self.row_index = session.state_rows.index
        self.stretch = StretchPlan(self.row_index, self.config.start_rad)
        record_segment_start(
            session, self.step, t_s, pos=self.pos, resumed=self._resumed,
            normalizer=self._normalizer_record(session),
        )  # fmt: skip
        if self.waiting:
            session.set_progress(
                "block",
                {"block_index": self.step.block_index, "waiting_for": "participant", "t_s": t_s},
            )

    def _normalizer_record(self, session: LiveSession) -> dict[str, Any]:
        """Which normaliser the segment's features use, with its maxima (stored)."""
        n = self.normalizer if self.normalizer is not None else session.normalizer
        values = {} if n is None else n.model_dump(mode="json")
        return {"source": self.normalizer_source, **values}

    # ----- the tick -------------------------------------------------------------------

    def on_tick(self, ctx: TickContext) -> None:
        s = ctx.session
        ctrl = self.controller
        if ctx.rows_norm is not None:
            for row in ctx.rows_norm:
                try:
                    ctrl.on_features(row)
                except Exception as exc:
                    s.faults.record("controller", ctx.t_s, f"on_features: {exc!r}")
            last = ctx.rows_norm[-1]
            self.u = (float(last[self._ch_flex]), float(last[self._ch_ext]))
        if not self.shown:  # (shown: past Ready and acknowledged, nothing left to do)
            self._virtual_participant(ctx.t_s, s)
        # At the tick's first step, before any of its steps: a pause or resume at the
        # tick's end would put the task clock ahead of the steps still to run (the task
        # then refused them as "t_s went backwards" and the tick's rows were lost).
        steps = ctx.step_t_s
        try:  # no front end, source or state: None (as nested getattr with a default)
            source = s.frontend.source.state.value
        except AttributeError:
            source = None
        if source == "lost" or self._paused_by_source:
            self._watch_source(float(steps[0]) if steps.shape[0] else ctx.t_s, s, source)
        if self.stretches and self._stretcher is not None:
            stretch_steps(self, s, self._stretcher, ctx.step_t_s)
        else:
            reference_steps(self, s, ctx.step_t_s)

    def _virtual_participant(self, t_s: float, s: LiveSession) -> None:
        """A virtual participant sees the screen tuple at once and reads the instructions
        for ``VIRTUAL_READ_S`` before it presses Ready itself."""
        if not s.virtual_participant or self.paused or self.done:
            return
        if self.waiting and t_s - self._t_start_s >= VIRTUAL_READ_S:
            self.ready(t_s, s, by="virtual_participant")
        if self.awaiting_task_shown:
            self.task_shown(t_s, s, None, by="virtual_participant")

    def _watch_source(self, t_s: float, s: LiveSession, state: str | None) -> None:
        """Pause (and abort the running trial) while the source is lost (``state``);
        resume when it streams again, if the pause was the loss's (module docstring)."""
        if state == "lost":
            # Only once the task is on the page: before that no trial starts anyway (the
            # page between a questionnaire and the task sends nothing for a moment).
            if self.shown and not (self.paused or self.waiting or self.done):
                self._abort_trial(t_s, s, "source_lost")  # nothing when none runs
                self.pause(t_s, s, reason="source_lost")
                self._paused_by_source = True
        elif self._paused_by_source:
            self._paused_by_source = False
            if self.paused and state == "streaming":
                self.resume(t_s, s, by="source")

    # ----- trials ---------------------------------------------------------------------

    def start_trial_at(self, t: float, s: LiveSession) -> None:
        """Start the segment's next trial at session time ``t`` [s] (stored, published)."""
        target_index = self.step.target_indices[self.pos]
        self._trial_t0 = t
        self.task_clock.new_trial()
        events = self.task.start_trial(self.task_clock.task_t(t), self.trial_index, target_index)
        payload = {
            **describe_block(self.step),
            # the participant's window and scale (None: no page reported one)
            "screen": s.participant_screen,
            "condition": self.step.block_kind,
            "target_index": target_index,
            "target_rad": self.config.targets_rad[target_index],
            "target_width_rad": self.width_rad,
        }
        store_trial_start(s, self.step, self.trial_index, t, payload)
        publish_trial_start(s, self.step, self.trial_index, t, events, payload)

    def task_events(self, events: Sequence[TaskEvent], t: float, s: LiveSession) -> None:
        """Store and publish the running trial's events; an outcome ends the trial."""
        for ev in events:
            rec = self._emit_task_event(ev, t, s)
            if isinstance(ev, _OUTCOME_EVENTS):
                self._end_trial(t, s, "success" if isinstance(ev, Success) else "timeout", rec)

    def _emit_task_event(self, ev: TaskEvent, t: float, s: LiveSession) -> dict[str, Any]:
        """Store and publish one task event of the running trial; returns its record."""
        rec = ev.to_record()
        kind = rec.pop("kind")
        rec.pop("t_s")
        s.emit(kind, t, rec, block_index=self.step.block_index, trial_index=self.trial_index)
        return rec

    def _end_trial(self, t: float, s: LiveSession, outcome: str, rec: dict[str, Any]) -> None:
        target_index = self.step.target_indices[self.pos]
        measures = {
            "elapsed_s": rec.get("elapsed_s"),
            "near_misses": rec.get("near_misses"),
            **self.task_clock.record(),
        }
        self._store_trial(t, s, outcome, target_index, measures)
        result = {
            "outcome": outcome,
            "trial_index": self.trial_index,
            "target_index": target_index,
            "target_deg": math.degrees(self.config.targets_rad[target_index]),
            **measures,
        }
        self.results.append(result)
        publish_trial_end(s, self.step, self.trial_index, t, result)
        self.pos += 1

    def _store_trial(
        self, t: float, s: LiveSession, outcome: str, target_index: int, measures: dict[str, Any]
    ) -> None:
        store_trial_end(
            s, self.step, self.trial_index, outcome, start_t_s=self._trial_t0, end_t_s=t,
            target_rad=self.config.targets_rad[target_index], target_width_rad=self.width_rad,
            measures=measures,
        )  # fmt: skip

    def _abort_trial(self, t: float, s: LiveSession, reason: str) -> None:
        if not self.task.state.active:
            return
        if self.paused:  # the pause so far belongs to the aborted attempt
            self.task_clock.close_attempt(t)
        for ev in self.task.abort(self.task_clock.task_t(t), reason):
            self._emit_task_event(ev, t, s)
        measures = {"reason": reason, **self.task_clock.record()}
        self._store_trial(t, s, "aborted", self.step.target_indices[self.pos], measures)

    def finish_segment(self, t: float, s: LiveSession) -> None:
        """Every trial of the segment is done (at ``t`` [s])."""
        self.done, self.outcome = True, "completed"
        record_segment_end(s, self.step, t, self.results)

    # ----- commands -------------------------------------------------------------------

    def ready(self, t_s: float, session: LiveSession, by: str = "participant") -> None:
        if not self.waiting:
            raise CommandRefusedError("The block is already running.")
        self.waiting = False
        session.emit("participant_ready", t_s, {"by": by}, block_index=self.step.block_index)

    def task_shown(
        self, t_s: float, session: LiveSession, trial_index: int | None, by: str = "participant"
    ) -> None:
        """The participant's page shows the task: the segment's trials may start.

        ``trial_index`` (0-based) is the trial the page is ready for; one from before
        this segment (a page that has not caught up) is refused, as is any while the
        instructions are shown."""
        if self.waiting:
            raise CommandRefusedError("The instructions are shown: press Ready first.")
        first, last = self.step.first_trial, self.step.first_trial + len(self.step.target_indices)
        if trial_index is not None and not first <= trial_index <= max(first, self.trial_index):
            raise CommandRefusedError(
                f"The page is ready for trial {trial_index + 1}; trials {first + 1} to {last}"
                f" run now, the next is trial {min(self.trial_index, last - 1) + 1}."
            )
        if self.shown:
            return
        self.shown = True
        session.emit(
            "task_shown",
            t_s,
            {"by": by, "trial_index": self.trial_index},
            block_index=self.step.block_index,
        )

    def pause(self, t_s: float, session: LiveSession, reason: str = "clinician") -> None:
        """Pause the block; ``reason`` "clinician" (the command) or "source_lost"."""
        if self.paused:
            raise CommandRefusedError("Already paused.")
        self.paused = True
        self._paused_by_source = False
        active = self.task.state.active
        self.task_clock.pause(t_s, active)
        session.emit(
            "paused",
            t_s,
            {"phase": self.phase, "trial_paused": active, "reason": reason},
            block_index=self.step.block_index,
            trial_index=self.trial_index if active else None,
        )

    def resume(self, t_s: float, session: LiveSession, by: str = "clinician") -> None:
        """Resume the block; ``by`` "clinician" (the command) or "source" (streams again)."""
        if not self.paused:
            raise CommandRefusedError("Not paused.")
        paused_s = self.task_clock.resume(t_s, self.task.state.active)
        self.paused = False
        self._paused_by_source = False
        session.emit(
            "resumed",
            t_s,
            {"phase": self.phase, "paused_s": paused_s, "by": by},
            block_index=self.step.block_index,
        )

    def abort_and_repeat(self, t_s: float, session: LiveSession) -> None:
        """Close the running trial as aborted and run it again (a new attempt)."""
        if not self.task.state.active:
            raise CommandRefusedError("No trial is in progress.")
        self._abort_trial(t_s, session, "abort_and_repeat")

    def abort(self, t_s: float, session: LiveSession) -> None:
        self._abort_trial(t_s, session, "abort")
        store_block_progress(session, self.step, "interrupted", t_s)
        session.emit("block_aborted", t_s, block_index=self.step.block_index)
        self.done, self.outcome = True, "aborted"

    # ----- display --------------------------------------------------------------------

    def frame(self, t_s: float) -> dict[str, Any]:
        return trials_frame(self, t_s)

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "normalizer_source": self.normalizer_source,
            "awaiting_task_shown": self.awaiting_task_shown,
        }

    def screen(self) -> Screen:
        st = self.task.state
        if self.waiting:
            return (None, None, None, self.instructions)
        return (float(self.sig.q_f_rad), st.target_rad if st.target_visible else None, None, None)

    @property
    def phase(self) -> str:  # type: ignore[override]
        return "instructions" if self.waiting else "block"
