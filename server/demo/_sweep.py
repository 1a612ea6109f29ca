"""``impedance-lab sweep``: the in-silico study over a grid of protocol settings.

A sweep is a grid of settings (each a key and its values; the grid is every
combination, a *point*) x seeds x the study's participants. Keys are either the
demo's own settings by name (``trials_per_block``, ``evaluations``: M's training
budget, ``b_max_iter``, ``px_per_deg``) or any protocol setting by dotted key path
(``screen.px_per_deg``, ``blocks.*.force_field.magnitude_percent``: the force field's
scale; ``_keys.py``). Unknown keys are refused by name, and every point's protocols
are built (so every value is validated) before anything runs.

Layout under the sweep's ``out``: ``sweep.json`` (the grid and the base settings; a
sweep continued in the same ``out`` must match), ``points/pNN/seed-S/`` one demo data
root per point and seed (its sessions, protocols and datasets, as ``demo`` writes
them), ``points/pNN/analysis/`` the point's analysis over its seeds, ``trainings/`` the
models trained so far by the digest of their inputs (a session whose training inputs
equal a stored one's gets that model, exactly: ``_reuse.py``), and ``sweep.csv``,
``sweep_sr.png`` and ``report.html`` (``_sweep_report.py``).

Every participant of every point and seed is one task on the same Dask client
(``server.cluster``), followed by its session's measures as soon as it finished
(``_run.run_with_measures``); each point then aggregates its sessions. Rerunning
the same sweep continues it: finished participants are recognised from their stores.
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from server.analysis import (
    AnalysisConfig,
    SessionResult,
    StudySummary,
    aggregate,
    analyze,
    compute_sessions,
)
from server.cluster import Report

from ._config import DemoConfig, ParticipantSpec, participant_specs
from ._identity import check_identity_file
from ._keys import UnknownKeyError, check_key
from ._participant import DemoPaths, ParticipantOutcome
from ._progress import ProgressPrinter
from ._protocol import DemoSettingsError, demo_protocols, study_blocks
from ._run import demo_client, participant_task, prepare_demo, run_with_measures

# The demo's own settings a sweep may vary by name (everything else: protocol keys).
DEMO_KEYS = ("trials_per_block", "evaluations", "b_max_iter", "px_per_deg")
SWEEP_FILE = "sweep.json"
TRAININGS_DIR = "trainings"  # the sweep's training store (``_reuse.py``)


def parse_value(text: str) -> Any:
    """A value of the command line: a JSON number, boolean or string (bare text)."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def parse_setting(text: str) -> tuple[str, tuple[Any, ...]]:
    """``"screen.px_per_deg=2,5,10"`` -> ``("screen.px_per_deg", (2, 5, 10))``."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not values.strip():
        raise DemoSettingsError(f"--set {text!r}: expected KEY=V1,V2,...")
    return key, tuple(parse_value(v.strip()) for v in values.split(","))


def check_sweep_key(key: str) -> None:
    """Refuse a key that is neither a demo setting nor a protocol setting, by name."""
    if key in DEMO_KEYS:
        return
    try:
        check_key(key)
    except UnknownKeyError as exc:
        demo_keys = ", ".join(DEMO_KEYS)
        raise DemoSettingsError(f"--set: {exc} (or one of the demo's: {demo_keys})") from None


@dataclass(frozen=True)
class SweepPoint:
    """One combination of the grid's values; ``name``: ``p01``, ``p02``, ..."""

    index: int
    values: dict[str, Any]

    @property
    def name(self) -> str:
        return f"p{self.index + 1:02d}"

    def label(self) -> str:
        return ", ".join(f"{k} = {v}" for k, v in self.values.items())


@dataclass(frozen=True)
class Sweep:
    """The grid (``settings``: key -> values, in order), the seeds, and the base
    settings of every point (``base.out`` is the sweep's folder)."""

    settings: dict[str, tuple[Any, ...]]
    seeds: tuple[int, ...]
    base: DemoConfig

    def points(self) -> list[SweepPoint]:
        keys = list(self.settings)
        combos = itertools.product(*(self.settings[k] for k in keys))
        return [SweepPoint(i, dict(zip(keys, c, strict=True))) for i, c in enumerate(combos)]

    def point_dir(self, point: SweepPoint) -> Path:
        return self.base.out / "points" / point.name

    def config(self, point: SweepPoint, seed: int) -> DemoConfig:
        """The demo settings of one point and seed (its own data root)."""
        demo = {k: v for k, v in point.values.items() if k in DEMO_KEYS}
        overrides = {
            **self.base.overrides,
            **{k: v for k, v in point.values.items() if k not in DEMO_KEYS},
        }
        update = {
            "out": self.point_dir(point) / f"seed-{seed}",
            "seed": seed,
            "analyze": False,
            # every point's sessions share one store: a point that varies nothing the
            # training reads gets the models of the first point that trained them
            "training_store": self.base.training_store or self.base.out / TRAININGS_DIR,
        }
        data = {**self.base.model_dump(), **update, **demo, "overrides": overrides}
        try:
            return DemoConfig.model_validate(data)
        except ValueError as exc:
            raise DemoSettingsError(f"{point.name} ({point.label()}): {exc}") from None

    def identity(self) -> dict[str, Any]:
        return {
            "settings": {k: list(v) for k, v in self.settings.items()},
            "seeds": list(self.seeds),
            "base": self.base.identity(),
        }


@dataclass(frozen=True)
class PointResult:
    point: SweepPoint
    sessions: tuple[ParticipantOutcome, ...]
    study: StudySummary
    report_html: Path | None


@dataclass(frozen=True)
class SweepResult:
    points: tuple[PointResult, ...]
    table_csv: Path
    figure_png: Path
    report_html: Path
    wall_s: float


def validate_sweep(sweep: Sweep) -> list[tuple[SweepPoint, int, DemoConfig]]:
    """Every point x seed's settings, each point's protocols built (values checked);
    nothing is written."""
    if not sweep.settings:
        raise DemoSettingsError("--set: give at least one setting to sweep")
    if not sweep.seeds:
        raise DemoSettingsError("--seeds: give at least one seed")
    for key, values in sweep.settings.items():
        check_sweep_key(key)
        if not values:
            raise DemoSettingsError(f"--set {key}: no values")
    runs = []
    for point in sweep.points():
        for seed in sweep.seeds:
            cfg = sweep.config(point, seed)
            try:
                demo_protocols(cfg)
            except DemoSettingsError as exc:
                raise DemoSettingsError(f"{point.name} ({point.label()}): {exc}") from None
            runs.append((point, seed, cfg))
    return runs


def _check_sweep_file(sweep: Sweep) -> None:
    check_identity_file(sweep.base.out / SWEEP_FILE, sweep.identity(), sweep.base.out, "a sweep")


def sweep_participant_task(
    spec: ParticipantSpec, cfg: DemoConfig, tag: str, report: Report
) -> ParticipantOutcome:
    """``participant_task`` with its messages named ``tag/code`` (one printer for all)."""

    def tagged(msg: dict[str, Any]) -> None:
        report({**msg, "code": f"{tag}/{msg.get('code')}"})

    return participant_task(spec, cfg, tagged)


def _participants(
    runs: Sequence[tuple[SweepPoint, int, DemoConfig]],
) -> list[tuple[str, ParticipantSpec, DemoConfig]]:
    out = []
    for point, seed, cfg in runs:
        for spec in participant_specs(cfg):
            out.append((f"{point.name}-s{seed}/{spec.code}", spec, cfg))
    return out


def _measure_point(
    point: SweepPoint,
    folders: list[str],
    out_dir: Path,
    config: AnalysisConfig,
    client: Any,
    point_reports: bool,
    measured: dict[str, SessionResult],
) -> tuple[StudySummary, Path | None]:
    if point_reports:
        a = analyze(
            folders,
            out_dir,
            config=config,
            session_reports=False,
            title=f"Sweep point {point.name}: {point.label()}",
            client=client,
            measured=measured,
        )
        return a.study, a.report_html
    results = compute_sessions(folders, config, client=client, measured=measured)
    return aggregate(results, config), None


def run_sweep(
    sweep: Sweep,
    *,
    say: Callable[[str], None] = print,
    point_reports: bool = True,
) -> SweepResult:
    """Run (or continue) ``sweep`` and write its table, figure and report."""
    from ._sweep_report import write_sweep_outputs

    t0 = time.perf_counter()
    runs = validate_sweep(sweep)
    _check_sweep_file(sweep)
    for _point, _seed, cfg in runs:
        prepare_demo(cfg, DemoPaths(cfg.out))
    people = _participants(runs)
    study = demo_protocols(runs[0][2])
    protocol = next(iter(study.values()))
    n_trials = sum(
        protocol.blocks[b].n_trials(len(protocol.targets)) for b in study_blocks(protocol)
    )
    # Trials per block may be swept: the printer's per-participant count is the first
    # point's, so its ETA is a rough one then.
    printer = ProgressPrinter(
        [ParticipantSpec(i + 1, tag, s.profile, s.seed, s.strategy) for i, (tag, s, _) in
         enumerate(people)],
        n_trials,
        sweep.base.workers,
        say,
    )  # fmt: skip
    points = sweep.points()
    say(
        f"sweep: {len(points)} point(s) x {len(sweep.seeds)} seed(s) x"
        f" {len(people) // max(1, len(runs))} participant(s) = {len(people)} sessions,"
        f" {sweep.base.scheduler or f'{sweep.base.workers} worker(s)'}, out {sweep.base.out}"
    )
    acfg = AnalysisConfig(mi_stride=sweep.base.mi_stride, workers=sweep.base.workers)
    with demo_client(sweep.base, len(people)) as client:
        tasks = [(tag, (s, cfg, tag.split("/")[0])) for tag, s, cfg in people]
        measured: dict[str, SessionResult] = {}
        if client is None:  # one worker: in this process
            outcomes = {tag: sweep_participant_task(*args, printer) for tag, args in tasks}
        else:
            outcomes, measured = run_with_measures(
                client, sweep_participant_task, tasks, printer, acfg, False, say, "session(s)"
            )
        results = []
        for point in points:
            mine = [o for tag, o in outcomes.items() if tag.startswith(f"{point.name}-")]
            say(f"analysing {point.name} ({point.label()}): {len(mine)} sessions ...")
            study_p, html = _measure_point(
                point,
                [o.folder for o in mine],
                sweep.point_dir(point) / "analysis",
                acfg,
                client,
                point_reports,
                measured,
            )
            results.append(PointResult(point, tuple(mine), study_p, html))
    sources = [v for o in outcomes.values() for v in o.trainings.values()]
    store = sweep.base.training_store or sweep.base.out / TRAININGS_DIR
    say(
        f"trainings: {sources.count('trained')} trained, {sources.count('reused')} reused"
        + (f" from {store}" if sweep.base.reuse_training else " (reuse off)")
    )
    table, figure, report = write_sweep_outputs(sweep, results)
    wall = time.perf_counter() - t0
    say(f"sweep done in {wall:.0f} s: {table}, {figure}, {report}")
    return SweepResult(tuple(results), table, figure, report, wall)
