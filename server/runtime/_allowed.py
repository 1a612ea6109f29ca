"""What the clinician may do next: one pure function of the session state.

``allowed_commands(facts)`` lists every clinician command (parameterised ones once
per argument: ``train`` per method, ``start_block`` per block) with ``allowed`` and,
when refused, the ``reason`` in words for a clinician. Every snapshot carries the
list and ``Engine.handle`` refuses a command with the same reason before anything
starts (``refusal``), so the dashboard renders buttons from it and re-implements no
rule. ``warning`` (with ``allowed`` true) marks a command that needs ``confirm: true``
(changing the source after calibration or training; abort-and-repeat of a trial).

Block and trial numbers in reasons count from 1, as the pages do; command arguments
(``index``) stay 0-based.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, TypedDict

# Activities whose pause is supported (the others refuse it: training, questionnaire,
# signal check).
_PAUSABLE = frozenset({"calibration", "acquisition", "block", "instructions"})
_PREPARE = ("start_calibration", "start_acquisition", "redo_repetition")


@dataclass(frozen=True, slots=True)
class BlockFacts:
    """One block of the protocol as the rules see it (``index`` 0-based)."""

    index: int
    name: str
    method: str
    completed: bool
    model_normalizer: bool  # the block's model carries its own normaliser


@dataclass(frozen=True, slots=True)
class SessionFacts:
    """Everything the rules read (built by ``SessionRunner.facts``; JSON-free)."""

    open: bool
    activity: str | None = None  # phase of the running activity ("block", "training" ...)
    paused: bool = False
    trial_active: bool = False  # a reaching trial is in progress (running or paused)
    can_redo: bool = False  # redo_repetition has something to redo now
    source: str | None = None
    calibrated: bool = False
    training_data: bool = False  # an acquisition step is done
    trainer: bool = True
    models: frozenset[str] = frozenset()
    complete: bool = False  # every plan step done
    next_step: str | None = None  # the command that next_step would run ("train" ...)
    next_method: str | None = None
    next_block: int | None = None
    blocks: tuple[BlockFacts, ...] = ()
    has_trials: bool = False  # at least one trial finished (a report has data)
    report_running: bool = False
    has_acquisition: bool = True  # the protocol has an acquisition step
    # the participant's page reported whether it shows every target (None: no report)
    targets_visible: bool | None = None
    methods: tuple[str, ...] = ("M", "B")
    extra: dict[str, Any] = field(default_factory=dict)


class AllowedCommand(TypedDict):
    command: str
    args: dict[str, Any]
    allowed: bool
    reason: str | None
    warning: str | None


def _entry(
    command: str, reason: str | None, warning: str | None = None, **args: Any
) -> AllowedCommand:
    return {
        "command": command,
        "args": args,
        "allowed": reason is None,
        "reason": reason,
        "warning": warning if reason is None else None,
    }


def _running(f: SessionFacts) -> str | None:
    if f.activity is None:
        return None
    what = "the block" if f.activity in ("block", "instructions") else f.activity.replace("_", " ")
    return f"{what[0].upper()}{what[1:]} is running: abort it first."


def _need_source(f: SessionFacts) -> str | None:
    return None if f.source is not None else "Connect an EMG source first."


def _train(f: SessionFacts, method: str) -> str | None:
    if not f.trainer:
        return "This server has no trainer configured."
    if not f.training_data:
        if not f.has_acquisition:
            return "The protocol records no training data (it has no acquisition step)."
        return f"Record the training data first: Train {method} needs a finished acquisition."
    return None


def _block(f: SessionFacts, b: BlockFacts) -> str | None:
    label = f"Block {b.index + 1} ({b.name})"
    if b.completed:
        return f"{label} is already completed."
    if b.method not in f.models:
        also = "" if f.calibrated else " (and calibrate: there is no normaliser either)"
        return f"Train {b.method} first: {label} uses the {b.method} model{also}."
    if not b.model_normalizer and not f.calibrated:
        return (
            f"Calibrate first: {label} needs a normaliser; the session has no calibration"
            f" and the {b.method} model carries none."
        )
    if f.targets_visible is False:
        return (
            "The participant's window does not show every target: enlarge the window"
            " (or full screen) on the participant's screen."
        )
    return _need_source(f)


def _source_warning(f: SessionFacts) -> str | None:
    done = [w for w, on in (("calibrated", f.calibrated), ("trained", bool(f.models))) if on]
    if f.source is None or not done:
        return None
    return (
        f"The session was {' and '.join(done)} with the {f.source} source; a new source"
        " changes the signals the normaliser and the models were fitted to. Confirm to"
        " switch anyway."
    )


def allowed_commands(f: SessionFacts) -> list[AllowedCommand]:
    """Every clinician command with whether it may be sent now and why not."""
    if not f.open:
        no = "Open or create a session first."
        out = [_entry("create_session", None), _entry("open_session", None)]
        for cmd in ("select_source", "signal_check", *_PREPARE, "next_step"):
            out.append(_entry(cmd, no))
        out += [_entry("train", no, method=m) for m in f.methods]
        out += [_entry(c, no) for c in ("pause", "resume", "abort", "abort_and_repeat")]
        out += [_entry(c, no) for c in ("skip_questionnaire", "report")]
        return out
    running = _running(f)
    complete = "The protocol is complete." if f.complete else None
    out = [
        _entry("create_session", running),
        _entry("open_session", running),
        _entry(
            "select_source",
            (
                f"Pause the {f.activity.replace('_', ' ')} before changing the source."
                if f.activity is not None and not f.paused
                else None
            ),
            _source_warning(f),
        ),
        _entry("signal_check", running or _need_source(f)),
        _entry("start_calibration", running or complete or _need_source(f)),
        _entry(
            "start_acquisition",
            running
            or complete
            or _need_source(f)
            or (None if f.calibrated else "Calibrate first: the features need the normaliser.")
            or (None if f.has_acquisition else "The protocol has no acquisition step."),
        ),
        _entry(
            "redo_repetition",
            None if f.can_redo else (complete or "There is no repetition or contraction to redo."),
        ),
    ]
    out += [_entry("train", running or complete or _train(f, m), method=m) for m in f.methods]
    out += [
        _entry("start_block", running or complete or _block(f, b), index=b.index) for b in f.blocks
    ]
    out.append(_entry("next_step", running or complete or _next(f)))
    pausable = f.activity in _PAUSABLE and not f.paused
    out.append(
        _entry(
            "pause",
            None
            if pausable
            else (
                "Nothing is running."
                if f.activity is None
                else "Already paused."
                if f.paused
                else f"The {f.activity.replace('_', ' ')} cannot be paused; abort it instead."
            ),
        )
    )
    out.append(_entry("resume", None if f.paused else "Nothing is paused."))
    out.append(_entry("abort", None if f.activity is not None else "Nothing is running."))
    out.append(
        _entry(
            "abort_and_repeat",
            None if f.trial_active else "No trial is in progress.",
            "The running trial is stored as aborted and run again. Confirm to abort it.",
        )
    )
    out.append(
        _entry(
            "skip_questionnaire",
            None if f.activity == "questionnaire" else "No questionnaire is waiting.",
        )
    )
    out.append(
        _entry(
            "report",
            "The report is being built."
            if f.report_running
            else None
            if f.has_trials
            else "No trial is finished yet: the report has nothing to analyse.",
        )
    )
    return out


def _next(f: SessionFacts) -> str | None:
    """Why next_step cannot run the next plan step (None: it can)."""
    kind = f.next_step
    if kind == "train" and f.next_method is not None:
        return _train(f, f.next_method)
    if kind == "start_block" and f.next_block is not None:
        for b in f.blocks:
            if b.index == f.next_block:
                return _block(f, b)
    if kind == "start_acquisition" and not f.calibrated:
        return "Calibrate first: the features need the normaliser."
    if kind in ("signal_check", "start_calibration", "start_acquisition"):
        return _need_source(f)
    return None


def _matches(entry: AllowedCommand, command: Any) -> bool:
    return all(getattr(command, k, None) == v for k, v in entry["args"].items())


def refusal(f: SessionFacts, command: Any) -> str | None:
    """The reason ``command`` is refused now (None: go ahead). A command with a
    ``warning`` needs ``confirm=True``; without it the warning is the reason."""
    kind = command.type
    entries = [e for e in allowed_commands(f) if e["command"] == kind]
    if not entries:
        return None  # not a rule-governed command (participant commands, ...)
    matching = [e for e in entries if _matches(e, command)]
    if not matching:
        if kind == "start_block":
            n = len(f.blocks)
            return f"There is no block {int(command.index) + 1}: the protocol has {n} blocks."
        return None
    e = matching[0]
    if not e["allowed"]:
        return e["reason"]
    if e["warning"] is not None and not getattr(command, "confirm", False):
        return e["warning"]
    return None
