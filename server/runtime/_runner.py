"""The session runner: walks the protocol plan, one activity at a time.

Plan steps (``server.task.make_plan``): signal check, calibration, acquisition,
training per method, then the blocks as trial segments with their questionnaires.
The clinician starts steps explicitly (``start_calibration``, ``train``,
``start_block`` ...) or in plan order (``next_step``). Within a block the runner
continues by itself: trials -> questionnaire -> next trials segment of the block; a
questionnaire declined by the participant or skipped by the clinician continues the
same way (its step is done, outcome "declined" / "skipped").

Building an activity (``prepare``) may be slow (a controller, a dataset) and runs on
the caller's thread without the engine lock; starting it (``begin``) and every tick
run under the lock on the loop thread. A plan step is done when its activity
completes (event ``step_done``, stored, so a reopened session knows); trials already
finished (success or timeout) are skipped when a segment is started again, which is
how a session resumes after a crash or an abort.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from server.runtime._act_acquisition import Acquisition
from server.runtime._act_questionnaire import DeclinedBy, Questionnaire
from server.runtime._act_setup import Calibration
from server.runtime._act_trials import Trials
from server.runtime._activity import (
    BLANK_SCREEN,
    Activity,
    CommandRefusedError,
    QuestionnaireClosedError,
    Screen,
    TickContext,
)
from server.runtime._allowed import AllowedCommand, SessionFacts, allowed_commands
from server.runtime._builders import RunnerDeps, build_activity, for_step
from server.runtime._intent import IntentControllerLike
from server.runtime._report import ReportJob, analysis_reporter, poll
from server.runtime._runner_state import describe_runner, runner_facts
from server.runtime._session import LiveSession
from server.runtime.commands import ControlKind, StartCommand
from server.runtime.payloads import session_info
from server.task import PlanStep, QuestionnaireStep, TrialsStep

__all__ = ["RunnerDeps", "SessionRunner"]

# Outcomes that finish a plan step: it is marked done (``step_done``) and the block
# goes on. A declined or skipped questionnaire ends its step like an answered one.
FINISHED_OUTCOMES = frozenset({"completed", "declined", "skipped"})


class SessionRunner:
    """Owns the current activity of one LiveSession."""

    def __init__(self, session: LiveSession, deps: RunnerDeps) -> None:
        self.session = session
        self.deps = deps
        self.activity: Activity | None = None
        self.last: Activity | None = None
        self.trials_done: set[tuple[int, int]] = set()
        self.blocks_started: set[int] = set()
        self.controllers: dict[int, IntentControllerLike] = {}
        self.finished = False
        self.report_running = False
        self.report_job: ReportJob | None = None
        self._n_results = 0

    # ----- state ----------------------------------------------------------------------

    @property
    def phase(self) -> str:
        if self.activity is not None:
            return "paused" if self.activity.paused else self.activity.phase
        if self.session.frontend is None:
            return "setup"
        return "done" if self.finished else "ready"

    def next_step(self) -> PlanStep | None:
        """The first plan step not done yet (None when the protocol is complete)."""
        for step in self.session.plan:
            if step.index not in self.session.steps_done:
                return step
        return None

    def describe(self) -> dict[str, Any]:
        """The "session" topic payload (and the snapshot's core): see ``_runner_state``."""
        return describe_runner(self)

    def facts(self) -> SessionFacts:
        """What the command rules (``_allowed``) read: a pure summary of the state."""
        return runner_facts(self)

    def allowed_commands(self) -> list[AllowedCommand]:
        return allowed_commands(self.facts())

    # ----- preparing activities (caller's thread, no lock): see _builders ------------

    def prepare(self, command: StartCommand) -> Activity:
        """Build the activity for a start command; raises CommandRefusedError with why."""
        return build_activity(self, command)

    # ----- running (loop thread, under the engine lock) ---------------------------------

    def begin(self, activity: Activity, t_s: float) -> None:
        if self.activity is not None:
            raise CommandRefusedError(f"{self.activity.phase} is running; abort it first")
        activity.start(t_s, self.session)
        self.activity = activity
        self._n_results = 0
        if isinstance(activity, Trials):
            self.blocks_started.add(activity.step.block_index)
            self.controllers[activity.step.block_index] = activity.controller
        self.session_changed(t_s)

    def start_report(self, t_s: float) -> None:
        """Start building the session's report (``_report``); refused while one runs."""
        if self.report_job is not None:
            raise CommandRefusedError("The report is being built.")
        reporter = self.deps.reporter or analysis_reporter
        self.report_job = ReportJob(reporter, self.session.store.folder)
        self.report_running = True
        self.session.set_progress("report", {"state": "running", "message": "starting"})
        self.session.emit("report_start", t_s)
        self.report_job.start(inline=self.deps.inline_training)
        self.session_changed(t_s)

    def on_tick(self, ctx: TickContext) -> None:
        if self.report_job is not None and poll(self.report_job, self.session, ctx.t_s):
            self.report_job, self.report_running = None, False
            self.session_changed(ctx.t_s)
        act = self.activity
        if act is None:
            return
        was_paused = act.paused
        act.on_tick(ctx)
        if isinstance(act, Trials):
            # "trial 3 of 4" on every page; "paused" when a lost source paused the block
            paused_changed = act.paused != was_paused
            n_results = len(act.results)
            if n_results != self._n_results or paused_changed:
                # results only grow within an activity (begin() counts from 0 again)
                for r in act.results[self._n_results :]:
                    self.trials_done.add((act.step.block_index, r["trial_index"]))
                self._n_results = n_results
                if not act.done:
                    self.session_changed(ctx.t_s)
        if act.done:
            self._ended(act, ctx.t_s)

    def _ended(self, act: Activity, t_s: float) -> None:
        s = self.session
        self.activity, self.last = None, act
        finished = act.outcome in FINISHED_OUTCOMES
        if finished and act.step_index is not None:
            s.steps_done.add(act.step_index)
            s.emit(
                "step_done",
                t_s,
                {"step_index": act.step_index, "phase": act.phase, "outcome": act.outcome},
            )
        s.emit("activity_end", t_s, {"phase": act.phase, "outcome": act.outcome}, store=False)
        if finished:
            follow = self._follow_up(act)
            if follow is not None:
                try:
                    self.begin(follow, t_s)
                    return
                except CommandRefusedError as exc:
                    s.emit("auto_advance_refused", t_s, {"reason": str(exc)})
        self.finished = self.next_step() is None
        self.session_changed(t_s)

    def _follow_up(self, act: Activity) -> Activity | None:
        """Within a block: trials -> its questionnaire -> the block's next segment."""
        plan = self.session.plan
        if act.step_index is None or act.step_index + 1 >= len(plan):
            return None
        nxt = plan[act.step_index + 1]
        if nxt.index in self.session.steps_done:
            return None
        if (
            isinstance(act, Trials)
            and isinstance(nxt, QuestionnaireStep)
            and nxt.block_index == act.step.block_index
        ):
            return for_step(self, nxt)
        if (
            isinstance(act, Questionnaire)
            and isinstance(nxt, TrialsStep)
            and nxt.block_index == act.step.block_index
            and not nxt.first_of_block
        ):
            return for_step(self, nxt)
        return None

    def control(self, kind: ControlKind, t_s: float) -> None:
        """pause / resume / abort / redo_repetition / ready on the current activity."""
        act = self.activity
        if act is None:
            if kind == "redo_repetition" and isinstance(self.last, Acquisition | Calibration):
                self._reopen(t_s)
                return
            raise CommandRefusedError(f"nothing is running ({self.phase})")
        if kind == "pause":
            act.pause(t_s, self.session)
        elif kind == "resume":
            act.resume(t_s, self.session)
        elif kind == "redo_repetition":
            act.redo(t_s, self.session)
        elif kind == "ready":
            act.ready(t_s, self.session)
        elif kind == "abort":
            act.abort(t_s, self.session)
            if act.done:
                self._ended(act, t_s)
                return
        else:
            raise CommandRefusedError(f"unknown control {kind!r}")
        self.session_changed(t_s)

    def _trials(self, what: str) -> Trials:
        act = self.activity
        if not isinstance(act, Trials):
            raise CommandRefusedError(f"No block is running: nothing to {what}.")
        return act

    def task_shown(self, t_s: float, trial_index: int | None) -> None:
        """The participant's page shows the task (see ``Trials.task_shown``)."""
        act = self._trials("show")
        was = act.shown
        act.task_shown(t_s, self.session, trial_index)
        if not was:
            self.session_changed(t_s)

    def screen_reported(self, t_s: float, screen: dict[str, Any]) -> None:
        """The participant's window and scale (stored with every trial from now on)."""
        s = self.session
        changed = s.participant_screen != screen
        s.participant_screen = dict(screen)
        if changed:
            s.emit("participant_screen", t_s, dict(screen))
            self.session_changed(t_s)  # a block may become (im)possible

    def abort_and_repeat(self, t_s: float) -> None:
        """Abort the running trial and run it again (see ``Trials.abort_and_repeat``)."""
        self._trials("abort").abort_and_repeat(t_s, self.session)
        self.session_changed(t_s)

    def _reopen(self, t_s: float) -> None:
        """Redo after the acquisition (or calibration) finished: reopen it."""
        act = self.last
        assert act is not None
        act.redo(t_s, self.session)
        act.done, act.outcome = False, ""
        if act.step_index is not None:
            self.session.steps_done.discard(act.step_index)
            self.session.emit("step_reopened", t_s, {"step_index": act.step_index})
        self.activity, self.last, self.finished = act, None, False
        self.session_changed(t_s)

    def _waiting_questionnaire(self) -> Questionnaire:
        act = self.activity
        if not isinstance(act, Questionnaire):
            raise CommandRefusedError("no questionnaire is waiting")
        return act

    def questionnaire_open_for(self, answers: Sequence[Any]) -> tuple[str, int]:
        """(questionnaire id, occasion) of the form waiting, if ``answers`` are for it;
        else ``QuestionnaireClosedError`` with what happened, in words for the person."""
        act = self.activity
        keys = {(a.questionnaire_id, a.block_index, a.occasion) for a in answers}
        if len(keys) != 1:
            raise QuestionnaireClosedError("a submission holds the answers of one questionnaire")
        ((ref, block_index, occasion),) = keys
        if isinstance(act, Questionnaire):
            q = act.info()
            if (q["questionnaire"], q["block_index"], q["occasion"]) == (
                ref,
                block_index,
                occasion,
            ):
                return ref, occasion
        last = self.last
        if isinstance(last, Questionnaire) and last.outcome in ("skipped", "declined"):
            who = "the clinician skipped it" if last.outcome == "skipped" else "it was declined"
            raise QuestionnaireClosedError(
                f"This questionnaire was closed before your answers arrived ({who});"
                " your answers were not stored."
            )
        raise QuestionnaireClosedError(
            "This questionnaire is not open now; your answers were not stored."
        )

    def questionnaire_answered(self, t_s: float, ref: str, occasion: int | None) -> None:
        last = self.last
        if (
            not isinstance(self.activity, Questionnaire)
            and isinstance(last, Questionnaire)
            and last.outcome == "completed"
            and last.step.ref == ref
            and (occasion is None or last.occasion == occasion)
        ):
            return  # closed when its answers were stored (Engine.store_answers)
        act = self._waiting_questionnaire()
        act.answered(t_s, self.session, ref, occasion)
        self._ended(act, t_s)

    def questionnaire_declined(
        self,
        t_s: float,
        *,
        by: DeclinedBy,
        at_utc: str,
        ref: str | None = None,
        block_index: int | None = None,
        occasion: int | None = None,
        reason: str = "",
    ) -> None:
        """End the waiting questionnaire without answers (declined by the participant,
        skipped by the clinician) and go on with the protocol as after answers."""
        act = self._waiting_questionnaire()
        act.declined(
            t_s,
            self.session,
            by=by,
            at_utc=at_utc,
            ref=ref,
            block_index=block_index,
            occasion=occasion,
            reason=reason,
        )
        self._ended(act, t_s)

    def frame(self, t_s: float) -> dict[str, Any]:
        return {} if self.activity is None else self.activity.frame(t_s)

    def screen(self) -> Screen:
        return BLANK_SCREEN if self.activity is None else self.activity.screen()

    def normalizer(self) -> Any:
        """The normaliser in use now: the running block's model's, else the calibration's."""
        act = self.activity
        if act is not None and act.normalizer is not None:
            return act.normalizer
        return self.session.normalizer

    def session_changed(self, t_s: float) -> None:
        """Publish the "session" payload (after any change of phase, activity or source)."""
        s = self.session
        s.publish(
            "session", session_info({"session_id": s.session_id, "t_s": t_s, **self.describe()})
        )
