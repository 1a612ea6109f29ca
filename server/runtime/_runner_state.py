"""What a session runner's state says: the "session" payload (``describe_runner``)
and the facts the command rules read (``runner_facts``). Both only read the runner.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from server.runtime._act_acquisition import Acquisition
from server.runtime._act_questionnaire import Questionnaire
from server.runtime._act_setup import Calibration
from server.runtime._act_trials import Trials
from server.runtime._allowed import BlockFacts, SessionFacts
from server.task import AcquisitionStep, TrainingStep, TrialsStep

if TYPE_CHECKING:
    from server.runtime._runner import SessionRunner

__all__ = ["describe_runner", "runner_facts"]

# The start command that runs a plan step of each kind (for the command rules).
_STEP_COMMANDS = {
    "signal_check": "signal_check",
    "calibration": "start_calibration",
    "acquisition": "start_acquisition",
    "training": "train",
    "trials": "start_block",
    "questionnaire": "questionnaire",
}


def describe_runner(runner: SessionRunner) -> dict[str, Any]:
    """The "session" topic payload (and the snapshot's core): plan, phase, activity.

    Participant-safe keys (the API's participant view keeps only these):
    ``phase, step_index, step_kind, block_kind, instructions, awaiting_ready,
    paused, questionnaire {id, block_index, occasion}, n_trials, trial_index,
    screen, message``.
    """
    nxt = runner.next_step()
    act = runner.activity
    p = runner.session.protocol
    out: dict[str, Any] = {
        "phase": runner.phase,
        "activity": None if act is None else act.describe(),
        "next_step": None if nxt is None else nxt.to_record(),
        "plan": runner.session.plan.to_records(),
        "steps_done": sorted(runner.session.steps_done),
        "step_index": None if act is None else act.step_index,
        "step_kind": None if act is None else act.phase,
        "block_kind": None,
        "instructions": None,
        "awaiting_ready": False,
        "awaiting_task_shown": False,
        "paused": bool(act is not None and act.paused),
        "questionnaire": None,
        "n_trials": None,
        "trial_index": None,
        "screen": {
            **p.screen.model_dump(mode="json"),
            "targets_deg": list(p.targets_deg),
            "start_deg": p.task.start_deg,
        },
        "message": None,
        # what the clinician may do now (every "session" message carries it, so a
        # dashboard never shows a button the server would refuse)
        "allowed_commands": [dict(c) for c in runner.allowed_commands()],
    }
    if isinstance(act, Trials):
        out.update(
            block_kind=act.step.block_kind,
            block_index=act.step.block_index,
            instructions=act.instructions,
            awaiting_ready=act.waiting,
            awaiting_task_shown=act.awaiting_task_shown,
            n_trials=act.step.block_trials,
            trial_index=act.trial_index if act.pos < len(act.step.target_indices) else None,
        )
    elif isinstance(act, Questionnaire):
        q = act.info()
        out["questionnaire"] = {
            "id": q["questionnaire"],
            "block_index": q["block_index"],
            "occasion": q["occasion"],
            "after_trial": q["after_trial"],
            "mid_block": q["mid_block"],
        }
    return out


def runner_facts(runner: SessionRunner) -> SessionFacts:
    """What the command rules (``_allowed``) read: a pure summary of the state."""
    s, act = runner.session, runner.activity
    plan = s.plan
    blocks = []
    for i, b in enumerate(s.protocol.blocks):
        steps = [st for st in plan if isinstance(st, TrialsStep) and st.block_index == i]
        model = s.models.get(b.method)
        blocks.append(
            BlockFacts(
                index=i,
                name=b.name,
                method=b.method,
                completed=bool(steps) and all(st.index in s.steps_done for st in steps),
                model_normalizer=isinstance(model, dict) and model.get("normalizer") is not None,
            )
        )
    nxt = runner.next_step()
    can_redo = isinstance(runner.last, Acquisition | Calibration) and act is None
    if isinstance(act, Acquisition):
        can_redo = bool(act.task.state.can_redo)
    elif isinstance(act, Calibration):
        can_redo = act.index > 0 or act.contracting
    acq = [st for st in plan if isinstance(st, AcquisitionStep)]
    return SessionFacts(
        open=True,
        activity=None if act is None else act.phase,
        paused=bool(act is not None and act.paused),
        trial_active=isinstance(act, Trials) and act.task.state.active,
        can_redo=can_redo,
        source=s.source_kind if s.frontend is not None else None,
        calibrated=s.normalizer is not None,
        training_data=runner.deps.external_dataset or any(st.index in s.steps_done for st in acq),
        trainer=runner.deps.trainer is not None,
        models=frozenset(s.models),
        complete=nxt is None,
        next_step=None if nxt is None else _STEP_COMMANDS.get(nxt.kind),
        next_method=getattr(nxt, "method", None) if isinstance(nxt, TrainingStep) else None,
        next_block=nxt.block_index if isinstance(nxt, TrialsStep) else None,
        blocks=tuple(blocks),
        has_trials=bool(runner.trials_done),
        report_running=runner.report_running,
        has_acquisition=bool(acq),
        targets_visible=(
            None
            if s.participant_screen is None
            else bool(s.participant_screen.get("targets_visible"))
        ),
    )
