"""The in-silico study: every participant (in worker processes), then the analysis.

``run_demo(cfg)``:

1. checks ``<out>/demo/config.json`` (a demo continued in the same ``out`` must have
   the same settings) and writes the demo's protocols (the study's and, with the
   amputee, the amputee's: ``_protocol.py``);
2. runs the participants (``_participant.run_participant``) on ``cfg.workers``
   spawned processes (one participant each at a time; M's training then uses one
   thread, so two workers fill two cores), their progress messages going through a
   queue to ``on_message`` (default: the printer's lines);
3. analyses the participants' sessions (``server.analysis.analyze``) into
   ``<out>/demo/analysis/`` and each session folder, and prints the table.

Each session is written by the engine as it runs, so a demo killed half-way leaves
valid sessions; run it again with the same ``out`` to continue them.
"""

from __future__ import annotations

import json
import os
import queue
import threading
import time
import traceback
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any

from server.analysis import AnalysisConfig, AnalysisOutput, analyze, study_table
from server.protocol import Protocol

from ._config import DemoConfig, ParticipantSpec, participant_specs
from ._engine import DemoRunError
from ._participant import DemoPaths, ParticipantOutcome, run_participant
from ._progress import ProgressPrinter
from ._protocol import DemoSettingsError, demo_protocols, study_blocks, write_protocol

CONFIG_FILE = "config.json"

_QUEUE: Any = None  # the worker's progress queue (set by _init_worker)


@dataclass(frozen=True)
class DemoResult:
    participants: tuple[ParticipantOutcome, ...]
    analysis: AnalysisOutput | None
    wall_s: float
    participants_wall_s: float
    analysis_wall_s: float


def _init_worker(q: Any, parent_pid: int | None = None) -> None:
    global _QUEUE
    _QUEUE = q
    if parent_pid is not None:
        threading.Thread(
            target=watch_parent, args=(parent_pid,), name="demo-parent-watch", daemon=True
        ).start()


def watch_parent(
    parent_pid: int,
    *,
    period_s: float = 1.0,
    exit_fn: Callable[[int], None] = os._exit,
    ppid: Callable[[], int] = os.getppid,
    wait: Callable[[float], bool] | None = None,
) -> None:
    """End this worker once ``parent_pid`` is no longer its parent (the demo was killed).

    A spawned pool worker outlives a killed parent and would go on simulating into the
    data root; the sessions it leaves are valid (the store survives SIGKILL), so exiting
    at once loses at most the last moments of a trial. ``wait`` (default: an Event's
    wait) paces the polling; tests inject ``ppid``, ``exit_fn`` and ``wait``.
    """
    pause = wait if wait is not None else threading.Event().wait
    while True:
        if ppid() != parent_pid:
            exit_fn(3)
            return
        pause(period_s)


def _worker(spec: ParticipantSpec, cfg: DemoConfig) -> ParticipantOutcome:
    try:
        return run_participant(spec, cfg, _QUEUE.put, threads=1)
    except Exception as exc:
        # Not every exception pickles back to the parent (e.g. ProtocolError): send text.
        tb = "".join(traceback.format_exception(exc))
        raise DemoRunError(f"participant {spec.code}: {type(exc).__name__}: {exc}\n{tb}") from None


def _check_config(cfg: DemoConfig, paths: DemoPaths) -> None:
    path = paths.demo / CONFIG_FILE
    ident = cfg.identity()
    if path.is_file():
        old = json.loads(path.read_text())
        if old != ident:
            diff = sorted(k for k in set(old) | set(ident) if old.get(k) != ident.get(k))
            raise DemoSettingsError(
                f"--out {cfg.out}: holds a demo with other settings ({', '.join(diff)});"
                " use a new --out or the same settings to continue it"
            )
        return
    paths.demo.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(ident, indent=2, sort_keys=True))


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
    specs: list[ParticipantSpec], cfg: DemoConfig, on_message: Callable[[dict], None]
) -> list[ParticipantOutcome]:
    if cfg.workers == 1 or len(specs) == 1:
        # In this process: M's training may use both cores.
        return [run_participant(s, cfg, on_message, threads=2) for s in specs]
    ctx = get_context("spawn")
    q = ctx.Queue()
    stop = threading.Event()

    def drain() -> None:
        while not stop.is_set() or not q.empty():
            try:
                on_message(q.get(timeout=0.2))
            except queue.Empty:
                continue

    pump = threading.Thread(target=drain, name="demo-progress", daemon=True)
    pump.start()
    out: dict[str, ParticipantOutcome] = {}
    try:
        with ProcessPoolExecutor(
            min(cfg.workers, len(specs)),
            mp_context=ctx,
            initializer=_init_worker,
            initargs=(q, os.getpid()),
        ) as pool:
            futs = {pool.submit(_worker, s, cfg): s.code for s in specs}
            for fut in as_completed(futs):
                out[futs[fut]] = fut.result()
    finally:
        stop.set()
        pump.join(5.0)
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
        f" block, M trained with {cfg.evaluations} evaluations, {cfg.workers} worker(s),"
        f" data root {cfg.out}"
    )
    outcomes = _run_participants(specs, cfg, on_message or printer)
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
        )
        say(study_table(analysis.study))
    t2 = time.perf_counter()
    say(
        f"demo done in {t2 - t0:.0f} s (participants {t1 - t0:.0f} s, analysis {t2 - t1:.0f} s)"
        + ("" if analysis is None else f"; report: {analysis.report_html}")
    )
    return DemoResult(tuple(outcomes), analysis, t2 - t0, t1 - t0, t2 - t1)
