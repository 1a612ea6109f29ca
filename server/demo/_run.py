"""The in-silico study: every participant as a task on Dask, then the analysis.

``run_demo(cfg)``:

1. checks ``<out>/demo/config.json`` (a demo continued in the same ``out`` must have
   the same settings) and writes the demo's protocols (the study's and, with the
   amputee, the amputee's: ``_protocol.py``);
2. runs the participants (``_participant.run_participant``) as tasks on Dask
   (``server.cluster``): an embedded cluster of ``cfg.workers`` single-threaded worker
   processes (one participant each at a time; M's training then uses one thread, so
   two workers fill two cores), or the scheduler at ``cfg.scheduler``. Their progress
   messages come back as Dask events to ``on_message`` (default: the printer's
   lines). With one worker and no scheduler everything runs in this process (M's
   training may then use two threads). A worker that dies mid-participant makes the
   scheduler run that participant again, which continues the session the dead
   worker left; a participant that fails is named in the DemoRunError, after the
   others have finished. On a cluster with training reuse (the default) each
   participant is first a training task (``train/<code>``: its training data, M and B
   into the run's training store, ``_participant.train_participant``), whose
   follow-up is the participant's session (it gets the stored models, bit for bit):
   smaller tasks pack the workers better, so the last participant does not run alone;
3. analyses the participants' sessions (``server.analysis.analyze``, on the same
   client) into ``<out>/demo/analysis/`` and each session folder, and prints the table.
   On a cluster each session's measures and its own report are a follow-up task of its
   participant (``measure_task``), run as soon as the participant finished and a worker
   is free (while the last participants still run), so the study's end only aggregates
   and draws the study's report. A measure task that fails is measured again there
   (and its error, if it stays, named there). With one worker in this process the
   sessions are measured after the participants, as ``impedance-lab analyze`` does.

Each session is written by the engine as it runs, so a demo killed half-way leaves
valid sessions; run it again with the same ``out`` to continue them (finished
participants are recognised from their stores and not run again).
"""

from __future__ import annotations

import contextlib
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from server.analysis import (
    AnalysisConfig,
    AnalysisOutput,
    SessionResult,
    analyze,
    measure_task,
    session_key,
    study_table,
)
from server.cluster import Report, TasksFailedError, open_client, run_tasks
from server.protocol import Protocol

from ._config import DemoConfig, ParticipantSpec, participant_specs
from ._engine import DemoRunError
from ._identity import check_identity_file
from ._participant import DemoPaths, ParticipantOutcome, run_participant, train_participant
from ._progress import ProgressPrinter
from ._protocol import demo_protocols, study_blocks, write_protocol

CONFIG_FILE = "config.json"
MEASURES_PREFIX = "measures/"  # task name of a session's measures: measures/<participant task>
TRAIN_PREFIX = "train/"  # task name of a participant's training ahead: train/<participant>
Tasks = list[tuple[str, Callable[..., Any], tuple[Any, ...]]]


@dataclass(frozen=True)
class DemoResult:
    participants: tuple[ParticipantOutcome, ...]
    analysis: AnalysisOutput | None
    wall_s: float
    participants_wall_s: float
    analysis_wall_s: float


def participant_task(spec: ParticipantSpec, cfg: DemoConfig, report: Report) -> ParticipantOutcome:
    """One participant on a Dask worker (one thread: a worker per core)."""
    try:
        return run_participant(spec, cfg, report, threads=1)
    except Exception as exc:
        # Not every exception pickles back to the client (e.g. ProtocolError): send text.
        tb = "".join(traceback.format_exception(exc))
        raise DemoRunError(f"participant {spec.code}: {type(exc).__name__}: {exc}\n{tb}") from None


def train_task(spec: ParticipantSpec, cfg: DemoConfig, report: Report) -> dict[str, str]:
    """A participant's training data and models ahead of its session, on a worker."""
    try:
        return train_participant(spec, cfg, report, threads=1)
    except Exception as exc:
        tb = "".join(traceback.format_exception(exc))
        raise DemoRunError(f"training of {spec.code}: {type(exc).__name__}: {exc}\n{tb}") from None


@contextlib.contextmanager
def demo_client(cfg: DemoConfig, n_tasks: int) -> Iterator[Any]:
    """The Dask client of ``cfg`` for ``n_tasks`` tasks (None: run in this process)."""
    if cfg.scheduler is None and min(cfg.workers, n_tasks) == 1:
        yield None
        return
    with open_client(cfg.scheduler, min(cfg.workers, n_tasks)) as client:
        yield client


def tasks_failed(exc: TasksFailedError, what: str) -> DemoRunError:
    """The demo's error for failed tasks: each named, and how to go on."""
    lines = [f"{f.name}: {f.reason}" for f in exc.failures]
    return DemoRunError(
        f"{len(lines)} {what} did not finish ({'; '.join(lines)}); the sessions written"
        " so far are kept: run the same command again to continue them"
    )


def _check_config(cfg: DemoConfig, paths: DemoPaths) -> None:
    check_identity_file(paths.demo / CONFIG_FILE, cfg.identity(), cfg.out, "a demo")


def prepare_demo(cfg: DemoConfig, paths: DemoPaths) -> dict[str, Protocol]:
    """Build the demo's protocols, check ``cfg`` against a demo already in ``paths``
    (refused before anything is written) and write the protocols; returns them by file
    name (the study's first)."""
    protocols = demo_protocols(cfg)
    _check_config(cfg, paths)
    for name, protocol in protocols.items():
        write_protocol(protocol, paths.protocols, name)
    return protocols


def measure_follow_up(
    config: AnalysisConfig | None, session_report: bool
) -> Callable[[str, Any], list[tuple[str, Callable[..., Any], tuple[Any, ...]]]]:
    """``run_tasks``' ``then``: a participant task's session measured with ``config``
    (nothing if None), under the name ``measures/<task>``."""

    def then(name: str, outcome: Any) -> list[tuple[str, Callable[..., Any], tuple[Any, ...]]]:
        if config is None or name.startswith(MEASURES_PREFIX):
            return []
        return [(MEASURES_PREFIX + name, measure_task, (outcome.folder, config, session_report))]

    return then


def split_measures(out: dict[str, Any]) -> tuple[dict[str, Any], dict[str, SessionResult]]:
    """``run_tasks``' results as ``({task: outcome}, {session_key: measures})`` (the
    trainings ahead left out)."""
    firsts = {n: r for n, r in out.items() if not n.startswith((MEASURES_PREFIX, TRAIN_PREFIX))}
    measured = {session_key(r.folder): r for n, r in out.items() if n.startswith(MEASURES_PREFIX)}
    return firsts, measured


def measures_done_line(name: str, res: Any) -> str | None:
    """The progress line of a finished measure task (None for a participant task)."""
    if not name.startswith(MEASURES_PREFIX):
        return None
    return (
        f"measures of {name[len(MEASURES_PREFIX) :]}: session {res.session_id},"
        f" {len(res.rows)} trials in {res.compute_s:.1f} s (on a worker)"
    )


def run_with_measures(
    client: Any,
    fn: Callable[..., Any],
    tasks: list[tuple[str, tuple[Any, ...]]],
    on_message: Callable[[dict[str, Any]], None],
    measure: AnalysisConfig | None,
    session_report: bool,
    say: Callable[[str], None],
    what: str,
    *,
    after: Callable[[str, Any], Tasks] | None = None,
) -> tuple[dict[str, Any], dict[str, SessionResult]]:
    """``run_tasks`` of ``tasks``, each followed by its session's measures (if
    ``measure``); returns ``({task: result}, {session_key: measures})``. Failed first
    tasks raise the demo's error naming them; failed measures are left out (measured
    again by the analysis)."""

    def on_result(name: str, res: Any) -> None:
        line = measures_done_line(name, res)
        if line is not None:
            say(line)

    measures = measure_follow_up(measure, session_report)

    def then(name: str, res: Any) -> Tasks:
        nexts = after(name, res) if after is not None else []
        return nexts or measures(name, res)

    try:
        out = run_tasks(client, fn, tasks, on_message, on_result=on_result, then=then)
    except TasksFailedError as exc:
        lost = [f for f in exc.failures if not f.name.startswith(MEASURES_PREFIX)]
        # A participant whose training ahead failed never ran: name the participant.
        if lost:
            raise tasks_failed(TasksFailedError(lost, exc.results), what) from None
        for f in exc.failures:
            say(f"{f.name} failed on the worker ({f.reason}); measured again below")
        out = exc.results
    return split_measures(out)


def _run_participants(
    specs: list[ParticipantSpec],
    cfg: DemoConfig,
    on_message: Callable[[dict], None],
    client: Any,
    measure: AnalysisConfig | None,
    say: Callable[[str], None],
) -> tuple[list[ParticipantOutcome], dict[str, SessionResult]]:
    if client is None:
        # In this process: M's training may use both cores.
        return [run_participant(s, cfg, on_message, threads=2) for s in specs], {}
    if not cfg.reuse_training:
        tasks = [(s.code, (s, cfg)) for s in specs]
        out, measured = run_with_measures(
            client, participant_task, tasks, on_message, measure, True, say, "participant(s)"
        )
        return [out[s.code] for s in specs], measured
    # Training ahead: each participant's training data and models are a task of their
    # own, followed by its session (which gets the stored models, bit for bit) and
    # then its measures. Three smaller tasks per participant fill the two workers more
    # evenly than one long one: the study's last participant no longer runs alone.
    by_code = {s.code: s for s in specs}

    def session_after_training(name: str, res: Any) -> Tasks:
        if not name.startswith(TRAIN_PREFIX):
            return []
        spec = by_code[name[len(TRAIN_PREFIX) :]]
        return [(spec.code, participant_task, (spec, cfg))]

    trainings = [(TRAIN_PREFIX + s.code, (s, cfg)) for s in specs]
    out, measured = run_with_measures(
        client, train_task, trainings, on_message, measure, True, say, "participant(s)",
        after=session_after_training,
    )  # fmt: skip
    return [out[s.code] for s in specs], measured


def run_demo(
    cfg: DemoConfig,
    *,
    say: Callable[[str], None] = print,
    on_message: Callable[[dict], None] | None = None,
) -> DemoResult:
    """Run (or continue) the demo of ``cfg``; see the module docstring."""
    t0 = time.perf_counter()
    paths = DemoPaths(cfg.out)
    protocols = prepare_demo(cfg, paths)
    specs = participant_specs(cfg)
    # Every participant runs the same blocks (the amputee's protocol changes only its
    # acquisition and questionnaire schedule), so the study protocol counts the trials.
    protocol = next(iter(protocols.values()))
    n_trials = sum(
        protocol.blocks[b].n_trials(len(protocol.targets)) for b in study_blocks(protocol)
    )
    printer = ProgressPrinter(specs, n_trials, cfg.workers, say)
    say(
        f"demo: {len(specs)} virtual participants ({cfg.participants} able-bodied"
        f"{', 1 amputee-like' if cfg.amputee else ''}), {cfg.trials_per_block} trials per"
        f" block, M trained with {cfg.evaluations} evaluations,"
        f" {cfg.scheduler or f'{cfg.workers} worker(s)'},"
        f" data root {cfg.out}"
    )
    acfg = AnalysisConfig(mi_stride=cfg.mi_stride, workers=cfg.workers) if cfg.analyze else None
    with demo_client(cfg, len(specs)) as client:
        outcomes, measured = _run_participants(specs, cfg, on_message or printer, client, acfg, say)
        t1 = time.perf_counter()
        analysis = None
        if acfg is not None:
            say("analysing the sessions ...")
            analysis = analyze(
                [o.folder for o in outcomes],
                paths.analysis,
                config=acfg,
                title=f"In-silico study: {len(specs)} virtual participants",
                progress=say,
                client=client,
                measured=measured,
            )
            say(study_table(analysis.study))
    t2 = time.perf_counter()
    say(
        f"demo done in {t2 - t0:.0f} s (participants {t1 - t0:.0f} s, analysis {t2 - t1:.0f} s)"
        + ("" if analysis is None else f"; report: {analysis.report_html}")
    )
    return DemoResult(tuple(outcomes), analysis, t2 - t0, t1 - t0, t2 - t1)
