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
   others have finished;
3. analyses the participants' sessions (``server.analysis.analyze``, on the same
   client) into ``<out>/demo/analysis/`` and each session folder, and prints the table.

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

from server.analysis import AnalysisConfig, AnalysisOutput, analyze, study_table
from server.cluster import Report, TasksFailedError, open_client, run_tasks
from server.protocol import Protocol

from ._config import DemoConfig, ParticipantSpec, participant_specs
from ._engine import DemoRunError
from ._identity import check_identity_file
from ._participant import DemoPaths, ParticipantOutcome, run_participant
from ._progress import ProgressPrinter
from ._protocol import demo_protocols, study_blocks, write_protocol

CONFIG_FILE = "config.json"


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


def _run_participants(
    specs: list[ParticipantSpec],
    cfg: DemoConfig,
    on_message: Callable[[dict], None],
    client: Any,
) -> list[ParticipantOutcome]:
    if client is None:
        # In this process: M's training may use both cores.
        return [run_participant(s, cfg, on_message, threads=2) for s in specs]
    tasks = [(s.code, (s, cfg)) for s in specs]
    try:
        out = run_tasks(client, participant_task, tasks, on_message)
    except TasksFailedError as exc:
        raise tasks_failed(exc, "participant(s)") from None
    return [out[s.code] for s in specs]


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
    with demo_client(cfg, len(specs)) as client:
        outcomes = _run_participants(specs, cfg, on_message or printer, client)
        t1 = time.perf_counter()
        analysis = None
        if cfg.analyze:
            say("analysing the sessions ...")
            analysis = analyze(
                [o.folder for o in outcomes],
                paths.analysis,
                config=AnalysisConfig(mi_stride=cfg.mi_stride, workers=cfg.workers),
                title=f"In-silico study: {len(specs)} virtual participants",
                progress=say,
                client=client,
            )
            say(study_table(analysis.study))
    t2 = time.perf_counter()
    say(
        f"demo done in {t2 - t0:.0f} s (participants {t1 - t0:.0f} s, analysis {t2 - t1:.0f} s)"
        + ("" if analysis is None else f"; report: {analysis.report_html}")
    )
    return DemoResult(tuple(outcomes), analysis, t2 - t0, t1 - t0, t2 - t1)
