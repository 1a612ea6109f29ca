"""Building the runner's activities from plan steps (on the caller's thread, no lock).

Slow parts live here: the controller of a block (``controller_factory``) and the
dataset of a training (``dataset_builder``). Preconditions are checked with a reason
the clinician sees (``CommandRefusedError``): a calibration normaliser before the
acquisition; before a block, its trained model, a normaliser (the model's own, else
the calibration's) and the model's channel map equal to the protocol's ``[channels]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, assert_never

import numpy as np

from server.control import ForceField
from server.features import Normalizer
from server.modelfile import check_channel_map
from server.protocol import Protocol
from server.runtime import commands as cmds
from server.runtime._act_acquisition import Acquisition
from server.runtime._act_questionnaire import Questionnaire
from server.runtime._act_setup import Calibration, SignalCheck
from server.runtime._act_training import DatasetBuilder, Training
from server.runtime._act_trials import Trials
from server.runtime._activity import Activity, CommandRefusedError
from server.runtime._intent import ControllerFactory
from server.runtime._report import Reporter
from server.runtime.commands import StartCommand
from server.runtime.ports import Trainer
from server.task import (
    AcquisitionStep,
    CalibrationStep,
    PlanStep,
    QuestionnaireStep,
    SignalCheckStep,
    TrainingStep,
    TrialsStep,
    cue_config,
    reaching_config,
)

if TYPE_CHECKING:
    from server.runtime._runner import SessionRunner


@dataclass(frozen=True, slots=True)
class RunnerDeps:
    """What the runner needs from outside (the engine's seams)."""

    controller_factory: ControllerFactory
    trainer: Trainer | None
    dataset_builder: DatasetBuilder
    inline_training: bool = False
    # True when dataset_builder brings its own data (the demo's synthesised dataset):
    # training then needs no acquisition step of the session.
    external_dataset: bool = False
    # builds the session's report (``_report``); None: the analysis package's
    reporter: Reporter | None = None
    # session time between hand-offs of buffered samples to the writer [s]
    flush_s: float = 0.04
    # False: durable records ride the writer's next interval commit (headless runs)
    records_wake: bool = True
    # the writer's SQLite settings: "live" (DESIGN §4) or "insilico" (headless runs)
    write_mode: str = "live"


def force_field_vector(protocol: Protocol, block_index: int, tau_max: float | None) -> np.ndarray:
    """The block's field as ``server.control`` vector (magnitude from the training max)."""
    ff = protocol.blocks[block_index].force_field
    assert ff is not None
    magnitude = ff.magnitude_nm(tau_max)
    if ff.region == "interval":
        lo, hi = ff.interval_deg  # type: ignore[misc]
        field = ForceField(
            region="interval",
            lo_rad=math.radians(lo),
            hi_rad=math.radians(hi),
            magnitude_nm=magnitude,
            ramp_rad=min(math.radians(2.0), 0.5 * math.radians(hi - lo)),
        )
    else:
        half = math.radians(ff.half_width_deg)
        field = ForceField(
            half_width_rad=half, magnitude_nm=magnitude, ramp_rad=min(math.radians(2.0), half)
        )
    return field.as_array()


def _find(runner: SessionRunner, cls: type, **match: Any) -> PlanStep | None:
    """The first step of ``cls`` (fields ``match``) not done yet, else the last one."""
    steps = [
        s
        for s in runner.session.plan
        if isinstance(s, cls) and all(getattr(s, k) == v for k, v in match.items())
    ]
    for s in steps:
        if s.index not in runner.session.steps_done:
            return s
    return steps[-1] if steps else None


def _missing(what: str) -> PlanStep:
    raise CommandRefusedError(f"the protocol has no {what} step")


def build_activity(runner: SessionRunner, command: StartCommand) -> Activity:
    """The activity for a start command; raises CommandRefusedError with the reason."""
    if runner.activity is not None:
        raise CommandRefusedError(f"{runner.activity.phase} is running; abort it first")
    s, p = runner.session, runner.session.protocol
    match command:
        case cmds.NextStep():
            nxt = runner.next_step()
            if nxt is None:
                raise CommandRefusedError("the protocol is complete")
            return for_step(runner, nxt)
        case cmds.SignalCheck():
            check = _find(runner, SignalCheckStep)
            return SignalCheck(None if check is None else check.index, p.signal_check.duration_s)
        case cmds.StartCalibration():
            return for_step(runner, _find(runner, CalibrationStep) or _missing("calibration"))
        case cmds.StartAcquisition():
            return for_step(runner, _find(runner, AcquisitionStep) or _missing("acquisition"))
        case cmds.Train(method=method):
            training = _find(runner, TrainingStep, method=method)
            if training is None:
                return _training(runner, None, method)
            return for_step(runner, training)
        case cmds.StartBlock(index=index):
            if not 0 <= index < len(p.blocks):
                n = len(p.blocks)
                raise CommandRefusedError(
                    f"There is no block {index + 1}: the protocol has {n} blocks."
                )
            for step in s.plan:
                if (
                    isinstance(step, TrialsStep)
                    and step.block_index == index
                    and step.index not in s.steps_done
                ):
                    return for_step(runner, step)
            name = p.blocks[index].name
            raise CommandRefusedError(f"Block {index + 1} ({name}) is already completed.")
        case _:
            assert_never(command)


def for_step(runner: SessionRunner, step: PlanStep) -> Activity:
    """The activity that executes plan ``step``."""
    s, p = runner.session, runner.session.protocol
    if isinstance(step, SignalCheckStep):
        return SignalCheck(step.index, step.duration_s)
    if isinstance(step, CalibrationStep):
        return Calibration(step.index, step.contractions, step.contraction_s, step.rest_s)
    if isinstance(step, AcquisitionStep):
        if s.normalizer is None:
            raise CommandRefusedError("calibrate first: the features need the normaliser")
        return Acquisition(step.index, cue_config(p))
    if isinstance(step, TrainingStep):
        return _training(runner, step.index, step.method)
    if isinstance(step, TrialsStep):
        return _trials(runner, step)
    if isinstance(step, QuestionnaireStep):
        block_trials = max(
            (t.block_trials for t in s.plan if isinstance(t, TrialsStep)
             and t.block_index == step.block_index),
            default=step.after_trial,
        )  # fmt: skip
        return Questionnaire(
            step, _occasion(runner, step), mid_block=step.after_trial < block_trials
        )
    raise CommandRefusedError(f"unknown plan step {step.kind!r}")


def _training(runner: SessionRunner, index: int | None, method: str) -> Training:
    deps = runner.deps
    if deps.trainer is None:
        raise CommandRefusedError("no trainer is configured on this server")
    try:
        dataset = deps.dataset_builder(runner.session)
    except (ValueError, OSError) as exc:
        raise CommandRefusedError(f"no training data: {exc}") from None
    return Training(index, method, deps.trainer, dataset, inline=deps.inline_training)


def _occasion(runner: SessionRunner, step: QuestionnaireStep) -> int:
    """0-based count of this questionnaire among its block's questionnaires."""
    same = [
        q
        for q in runner.session.plan
        if isinstance(q, QuestionnaireStep) and q.block_index == step.block_index
    ]
    return next(i for i, q in enumerate(same) if q.index == step.index)


def _model_normalizer(model: Any, method: str, n_channels: int) -> Normalizer | None:
    """The normaliser a model was trained with (its ``normalizer`` field), if any."""
    if not isinstance(model, dict) or model.get("normalizer") is None:
        return None
    try:
        normalizer = Normalizer.model_validate(model["normalizer"])
    except ValueError as exc:
        raise CommandRefusedError(f"the {method} model's normalizer: {exc}") from None
    if normalizer.n_channels != n_channels:
        raise CommandRefusedError(
            f"the {method} model expects {normalizer.n_channels} channels,"
            f" the session records {n_channels}"
        )
    return normalizer


def _trials(runner: SessionRunner, step: TrialsStep) -> Trials:
    s, p = runner.session, runner.session.protocol
    model = s.models.get(step.method)
    if model is None:
        also = "" if s.normalizer is not None else " (and calibrate: no normaliser either)"
        raise CommandRefusedError(
            f"train the {step.method} model for this block first (step {step.index}){also}"
        )
    # The features are normalised by the model's own normaliser (the maxima it was
    # trained with), else by the session's calibration; the block records which.
    normalizer = _model_normalizer(model, step.method, s.n_channels)
    if normalizer is None and s.normalizer is None:
        raise CommandRefusedError(
            "no normaliser for the controller's features: the session has no calibration"
            f" and the {step.method} model carries none (no 'normalizer' field); calibrate first"
        )
    normalizer_source = "model" if normalizer is not None else "calibration"
    # One channel map: the model must have been trained on the protocol's [channels].
    try:
        check_channel_map(model, p.channels, f"step {step.index}", "this session's protocol")
    except ValueError as exc:
        raise CommandRefusedError(str(exc)) from None
    ctrl = runner.controllers.get(step.block_index)
    if ctrl is None:
        try:
            ctrl = runner.deps.controller_factory(model)
        except Exception as exc:
            raise CommandRefusedError(f"cannot build the controller: {exc}") from None
    first_pos = 0  # the first trial of the segment not finished yet
    while first_pos < len(step.target_indices) and (
        (step.block_index, step.first_trial + first_pos) in runner.trials_done
    ):
        first_pos += 1
    resumed = step.block_index in runner.blocks_started and (first_pos > 0 or step.first_of_block)
    field = None
    if step.force_field:
        field = force_field_vector(p, step.block_index, s.tau_f_max_nm.get(step.method))
    return Trials(
        step,
        reaching_config(p),
        ctrl,
        field_vector=field,
        instructions=p.blocks[step.block_index].instructions,
        channels=p.channels,
        first_pos=first_pos,
        resumed=resumed,
        normalizer=normalizer,
        normalizer_source=normalizer_source,
    )
