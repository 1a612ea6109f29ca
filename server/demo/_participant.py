"""One virtual participant of the study, start to end (runs in a worker process).

Each participant runs its own protocol file (``ParticipantSpec.protocol_file``: the
study's, or the amputee's, see ``_protocol.py``), which also sets its virtual source's
contact distance and start (``ParticipantSpec.source_settings``).

1. synthesise the training data (``server.participants.synthesize_dataset``: the
   protocol's acquisition, 15 + 15 cue repetitions, the amputee's 15 flexion-extension
   only, stored like a recorded block under ``<out>/demo/datasets/<code>/``);
2. open the participant's session in the engine (create it, or continue the one a
   killed demo left), connect the virtual participant, calibrate (the runtime's
   calibration; the blocks normalise with their model's normaliser, the one the
   training computed), train M and B (``train`` commands: the runtime's Training
   activity with ``server.training.SessionTrainer``; models stored in the session;
   a training whose inputs equal one already in the run's training store is not run
   again: the session gets the stored model, marked ``reused``, ``_reuse.py``);
3. run each free-space and force-field block (``start_block``, the participant's
   ``ready``); questionnaires (after a block; the amputee's also within it) are shown
   and left unanswered (the clinician's ``skip_questionnaire``, recorded as
   ``questionnaire_skipped``).

Steps already done in a continued session (calibrated, trained, blocks completed,
trials finished) are skipped by the same checks, so a rerun resumes.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from server.participants import synthesize_dataset
from server.protocol import Protocol, load_protocol
from server.runtime import Role
from server.storage import DataRoot, SessionStore
from server.training import SessionTrainer, TrainingDataset, load_dataset, training_settings

from ._config import DemoConfig, ParticipantSpec
from ._engine import DemoRunError, HeadlessEngine
from ._protocol import study_blocks
from ._reuse import ReusingTrainer, TrainingStore

Report = Callable[[dict[str, Any]], None]
TRAIN_PROGRESS_S = 10.0  # wall seconds between training progress messages


@dataclass(frozen=True)
class DemoPaths:
    """Where a demo keeps its files inside the data root ``out``."""

    out: Path

    @property
    def demo(self) -> Path:
        return self.out / "demo"

    @property
    def protocols(self) -> Path:
        return self.demo / "protocols"

    @property
    def datasets(self) -> Path:
        return self.demo / "datasets"

    @property
    def analysis(self) -> Path:
        return self.demo / "analysis"

    @property
    def trainings(self) -> Path:
        """The demo's own training store (a sweep's points share the sweep's)."""
        return self.demo / "trainings"


@dataclass
class ParticipantOutcome:
    """What a participant's run did (returned to the orchestrator)."""

    code: str
    session_id: str
    folder: str
    resumed: bool
    trials: int = 0
    successes: int = 0
    timings_s: dict[str, float] = field(default_factory=dict)
    sim_s: float = 0.0
    trainings: dict[str, str] = field(default_factory=dict)  # method -> trained / reused


class _ReportingTrainer:
    """``SessionTrainer`` whose progress also goes to the demo's report (throttled)."""

    def __init__(self, inner: SessionTrainer, code: str, report: Report) -> None:
        self.inner, self.code, self.report = inner, code, report

    def train(self, method: str, dataset: Any, progress_cb: Callable[[dict], object]) -> dict:
        last = [0.0]

        def cb(info: dict[str, Any]) -> object:
            now = time.perf_counter()
            if now - last[0] >= TRAIN_PROGRESS_S:
                last[0] = now
                self.report({"kind": "training", "code": self.code, **info})
            return progress_cb(info)

        return self.inner.train(method, dataset, cb)


def _dataset(spec: ParticipantSpec, protocol: Protocol, folder: Path, report: Report) -> Path:
    """The participant's synthesised training data (made again if a kill left it partial)."""
    if folder.exists():
        try:
            if any(e.kind == "acquisition_end" for e in SessionStore.open(folder).events()):
                return folder
        except (OSError, ValueError):
            pass
        shutil.rmtree(folder)
    report({"kind": "stage", "code": spec.code, "stage": "synthesising the training data"})
    folder.parent.mkdir(parents=True, exist_ok=True)
    synthesize_dataset(folder, spec.seed, spec.profile, protocol)
    return folder


def _training_data(
    spec: ParticipantSpec, protocol: Protocol, paths: DemoPaths, report: Report
) -> TrainingDataset:
    """The participant's synthesised training data, split as its protocol says."""
    folder = _dataset(spec, protocol, paths.datasets / spec.code, report)
    t = protocol.training
    return load_dataset(folder, train_fraction=t.train_fraction, split_seed=t.split_seed)


def _sessions(root: DataRoot, spec: ParticipantSpec) -> list[str]:
    """The ids of ``spec``'s sessions under ``root``, in the data root's order."""
    return root.sessions_of(spec.code) if spec.code in root.participants() else []


def _finished_session(root: DataRoot, sid: str, protocol: Protocol) -> SessionStore | None:
    """The session if every study block is completed and both models are stored (read
    only: a finished session is not reopened, so nothing is appended to it)."""
    store = root.open_session(sid)
    done = {b.block_index for b in store.blocks() if b.status == "completed"}
    if set(study_blocks(protocol)) <= done and {m.kind for m in store.models()} >= {"M", "B"}:
        return store
    return None


def _model_sources(store: SessionStore) -> dict[str, str]:
    """Method -> "reused" (the stored model has a ``reused`` record of another session)
    or "trained" (here, or ahead of the session by ``train_participant``: a record
    without a session)."""
    return {m.kind: _source(m.parameters) for m in store.models()}


def _source(doc: dict[str, Any]) -> str:
    reused = doc.get("reused")
    if not isinstance(reused, dict) or reused.get("session_id") is None:
        return "trained"
    return "reused"


def _finished_trials(store: SessionStore) -> tuple[int, int]:
    """(trials finished, successes) of a session, every attempt of every run."""
    outcomes = [t.outcome for t in store.trials()]
    return sum(o in ("success", "timeout") for o in outcomes), outcomes.count("success")


def _block_done(state: dict[str, Any], block_index: int) -> bool:
    steps = [
        s["index"]
        for s in state.get("plan", [])
        if s.get("kind") == "trials" and s.get("block_index") == block_index
    ]
    return bool(steps) and set(steps) <= set(state.get("steps_done", []))


def _trainer(
    spec: ParticipantSpec, cfg: DemoConfig, protocol: Protocol, report: Report, threads: int
) -> tuple[Any, ReusingTrainer | None]:
    """The participant's trainer (``SessionTrainer`` reporting to ``report``), wrapped
    in a ``ReusingTrainer`` on the run's training store when ``cfg.reuse_training``."""
    paths = DemoPaths(cfg.out)
    ms, bs = training_settings(protocol, threads)
    trainer: Any = _ReportingTrainer(
        SessionTrainer(protocol.training.m.bounds, ms, bs), spec.code, report
    )
    if not cfg.reuse_training:
        return trainer, None
    if cfg.training_store is None:
        tstore = TrainingStore(paths.trainings, root=cfg.out)
    else:  # a sweep's, in its --out
        tstore = TrainingStore(cfg.training_store)
    reusing = ReusingTrainer(
        trainer, tstore, protocol, ms, bs, participant=spec.code, report=report
    )
    return reusing, reusing


def train_participant(
    spec: ParticipantSpec, cfg: DemoConfig, report: Report, *, threads: int = 1
) -> dict[str, str]:
    """Synthesise ``spec``'s training data and train its M and B into the run's training
    store, ahead of its session (which then gets the stored models: ``_reuse.py``, bit
    for bit the same). Returns method -> "trained" / "reused" ({} for a participant
    whose session is finished). Needs ``cfg.reuse_training``: without a store there is
    nothing to train ahead into."""
    if not cfg.reuse_training:
        raise ValueError("train_participant: needs reuse_training (the models go to its store)")
    paths = DemoPaths(cfg.out)
    protocol = participant_protocol(spec, paths)
    root = DataRoot(cfg.out)
    existing = _sessions(root, spec)
    if existing and _finished_session(root, existing[-1], protocol) is not None:
        return {}
    dataset = _training_data(spec, protocol, paths, report)
    _, reusing = _trainer(spec, cfg, protocol, report, threads)
    assert reusing is not None
    for method in ("M", "B"):
        report({"kind": "stage", "code": spec.code, "stage": f"training {method} (ahead)"})
        reusing.train(method, dataset, lambda info: None)
    report({"kind": "trained", "code": spec.code, "outcomes": dict(reusing.outcomes)})
    return dict(reusing.outcomes)


def participant_protocol(spec: ParticipantSpec, paths: DemoPaths) -> Protocol:
    """The protocol ``spec``'s session runs: its own file in ``paths.protocols``."""
    return load_protocol(paths.protocols / spec.protocol_file)


def run_participant(
    spec: ParticipantSpec, cfg: DemoConfig, report: Report, *, threads: int = 1
) -> ParticipantOutcome:
    """Run (or continue) ``spec``'s session; ``report`` gets progress messages (dicts)."""
    paths = DemoPaths(cfg.out)
    protocol = participant_protocol(spec, paths)
    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    root = DataRoot(cfg.out)
    existing = _sessions(root, spec)
    finished = _finished_session(root, existing[-1], protocol) if existing else None
    if finished is not None:
        n, ok = _finished_trials(finished)
        out = ParticipantOutcome(
            spec.code,
            finished.session_id,
            str(finished.folder),
            True,
            n,
            ok,
            {"total": 0.0},
            trainings=_model_sources(finished),
        )
        report({"kind": "session", "code": spec.code, "session_id": out.session_id,
                "resumed": True, "finished": True})  # fmt: skip
        report({"kind": "participant_done", "code": spec.code, "outcome": out.__dict__})
        return out
    dataset = _training_data(spec, protocol, paths, report)
    timings["dataset"] = time.perf_counter() - t0
    trainer, reusing = _trainer(spec, cfg, protocol, report, threads)
    failures: list[str] = []

    def on_event(ev: dict[str, Any]) -> None:
        kind = ev.get("kind")
        if kind == "trial_end":
            report({"kind": "trial", "code": spec.code, **_trial_fields(ev)})
        elif kind in ("training_failed", "calibration_failed"):
            failures.append(f"{kind}: {ev.get('error') or ev.get('reason')}")

    he = HeadlessEngine(
        cfg.out,
        paths.protocols,
        trainer=trainer,
        dataset=dataset,
        tick_hz=cfg.tick_hz,
        on_event=on_event,
    )
    sim = 0.0
    try:
        if existing:
            he.cmd(type="open_session", session_id=existing[-1])
        else:
            he.cmd(type="create_session", participant_code=spec.code, protocol=spec.protocol_file)
        state = he.state()
        sid = str(state["session_id"])
        if reusing is not None:
            reusing.session_folder = cfg.out / sid
        # A continued session (a rerun demo, or a task rerun after its worker died) has
        # trials done already: the progress printer's count and ETA start from them.
        done_before = _finished_trials(root.open_session(sid))[0] if existing else 0
        report({"kind": "session", "code": spec.code, "session_id": sid,
                "resumed": bool(existing), "trials_done": done_before})  # fmt: skip
        he.cmd(type="select_source", kind="virtual", settings=spec.source_settings(protocol))
        if not he.state().get("calibrated"):
            report({"kind": "stage", "code": spec.code, "stage": "calibration"})
            he.cmd(type="start_calibration")
            sim += he.run_until(lambda: he.phase != "calibration", max_s=600.0)
        for method in ("M", "B"):
            if method in he.state().get("models", []):
                continue
            report({"kind": "stage", "code": spec.code, "stage": f"training {method}"})
            t = time.perf_counter()
            he.cmd(type="train", method=method)  # inline: returns when trained
            sim += he.run_until(lambda: he.phase != "training", max_s=60.0)
            timings[f"train_{method}"] = time.perf_counter() - t
            if method not in he.state().get("models", []):
                raise DemoRunError(f"{spec.code}: training {method} failed: {failures}")
        task = protocol.task
        for b in study_blocks(protocol):
            block = protocol.blocks[b]
            n = block.n_trials(len(protocol.targets))
            max_s = n * (task.timeout_s + (task.rest_max_s or task.rest_s) + 5.0) + 60.0
            t = time.perf_counter()
            while not _block_done(he.state(), b):
                report({"kind": "block", "code": spec.code, "block": block.name, "trials": n})
                he.cmd(type="start_block", index=b)
                he.cmd(Role.PARTICIPANT, ok=False, type="ready")  # refused when resuming
                sim += he.run_until(lambda: he.phase not in ("block", "instructions"), max_s)
                while he.phase == "questionnaire":  # nobody answers: shown, then skipped
                    he.cmd(type="skip_questionnaire", reason=_NO_OPINIONS)
                    sim += he.run_until(lambda: he.phase not in ("block", "instructions"), max_s)
                if failures:
                    raise DemoRunError(f"{spec.code}: {failures}")
            timings[f"block_{b}"] = time.perf_counter() - t
    finally:
        he.stop()
    timings["total"] = time.perf_counter() - t0
    store = root.open_session(sid)
    n, ok = _finished_trials(store)
    out = ParticipantOutcome(spec.code, sid, str(cfg.out / sid), bool(existing), n, ok,
                             timings, sim, _model_sources(store))  # fmt: skip
    report({"kind": "participant_done", "code": spec.code, "outcome": out.__dict__})
    return out


_NO_OPINIONS = "in-silico study: a virtual participant has no opinions to give"


def _trial_fields(ev: dict[str, Any]) -> dict[str, Any]:
    return {
        "block_index": ev.get("block_index"),
        "trial_index": ev.get("trial_index"),
        "trials_in_block": ev.get("trials_in_block"),
        "outcome": ev.get("outcome"),
        "elapsed_s": ev.get("elapsed_s"),
    }
