"""The engine's health and loop timing as typed payloads (staff only).

``EngineHealth`` is the ``"health"`` topic's message and ``Snapshot.health``: the live
loop's figures over the last minute (``_health.HealthWindow``), or the engine process's
death while it is down (``_process_death.down_health``). ``LoopInfo`` is
``Snapshot.loop``: the loop's figures since it started (``_stats.LoopStats``).
``EngineStats`` is ``EngineAPI.stats()``: both, with the publisher's, the faults' and the
collector's counters and, from an engine process, its relay's. Durations
in seconds; the dashboard's health pill (web/static/js/dash_health.js) reads these
names. The participant receives neither: machine load says nothing about the condition,
but it is not the task page's business.
"""

# The payloads are msgspec Structs, which copy a mutable default for every instance;
# ruff cannot see that through the base class imported from _payload_base.
# ruff: noqa: RUF012

from typing import Annotated, ClassVar

from server.runtime._payload_base import STAFF, Payload, Visibility
from server.runtime._stats import LoopStats

__all__ = ["EngineHealth", "EngineStats", "GcPauses", "HealthBudget", "LoopInfo", "loop_info"]


class HealthBudget(Payload, kw_only=True):
    """DESIGN §5's budgets the health ``level`` is judged against."""

    audience: ClassVar[Visibility] = STAFF
    tick_p99_s: Annotated[float, STAFF]
    lateness_p99_s: Annotated[float, STAFF]
    missed_deadlines: Annotated[int, STAFF]


class EngineHealth(Payload, kw_only=True):
    """Engine health: ``state`` running | stopped | down, ``level`` ok | warn | bad.

    The counts are over ``window_s`` (None while the engine process is down)."""

    audience: ClassVar[Visibility] = STAFF
    state: Annotated[str, STAFF]
    level: Annotated[str, STAFF]
    message: Annotated[str, STAFF]
    t_s: Annotated[float | None, STAFF] = None  # loop clock
    window_s: Annotated[float, STAFF] = 0.0
    ticks: Annotated[int, STAFF] = 0
    tick_p99_s: Annotated[float | None, STAFF] = None
    lateness_p99_s: Annotated[float | None, STAFF] = None
    missed_deadlines: Annotated[int | None, STAFF] = None
    overruns: Annotated[int | None, STAFF] = None
    tick_errors: Annotated[int | None, STAFF] = None
    scheduling: Annotated[str | None, STAFF] = None  # "SCHED_FIFO priority 10", "normal"
    cpus: Annotated[list[int], STAFF] = []  # the CPUs the engine may run on
    engine_mode: Annotated[str, STAFF] = "inline"  # inline | process
    pid: Annotated[int | None, STAFF] = None
    can_restart: Annotated[bool, STAFF] = False
    restarts: Annotated[int | None, STAFF] = None  # engine process restarts so far
    exitcode: Annotated[int | None, STAFF] = None  # of the dead engine process
    budget: Annotated[HealthBudget | None, STAFF] = None


class LoopInfo(Payload, kw_only=True):
    """The loop's timing since it started (``LoopRunner.stats``)."""

    audience: ClassVar[Visibility] = STAFF
    ticks: Annotated[int, STAFF]
    missed_deadlines: Annotated[int, STAFF]
    overruns: Annotated[int, STAFF]
    tick_errors: Annotated[int, STAFF]
    compute_p50_s: Annotated[float, STAFF]
    compute_p99_s: Annotated[float, STAFF]
    compute_max_s: Annotated[float, STAFF]
    lateness_p50_s: Annotated[float, STAFF]
    lateness_p99_s: Annotated[float, STAFF]
    lateness_max_s: Annotated[float, STAFF]


class GcPauses(Payload, kw_only=True):
    """The garbage collector's pauses of one generation (``_gc.GcMonitor``)."""

    audience: ClassVar[Visibility] = STAFF
    count: Annotated[int, STAFF]
    max_ms: Annotated[float, STAFF]
    p99_ms: Annotated[float, STAFF]


class EngineStats(Payload, kw_only=True):
    """Diagnostics for the dashboard and tools (``EngineAPI.stats``, ``GET /api/stats``).

    ``loop`` is None while the engine process is down; the relay counters are those of
    ``EngineProcess`` (None for an engine in the web process)."""

    audience: ClassVar[Visibility] = STAFF
    loop: Annotated[LoopInfo | None, STAFF] = None
    health: Annotated[EngineHealth | None, STAFF] = None
    publish: Annotated[dict[str, int], STAFF] = {}  # the publish pump's counters
    faults: Annotated[dict[str, int], STAFF] = {}  # count per fault kind
    gc: Annotated[dict[str, GcPauses], STAFF] = {}  # per generation ("gen0" ..)
    relayed: Annotated[int | None, STAFF] = None
    relay_errors: Annotated[int | None, STAFF] = None
    relay_coalesced: Annotated[int | None, STAFF] = None
    deaths: Annotated[int | None, STAFF] = None  # engine processes that died


def loop_info(stats: LoopStats) -> LoopInfo:
    """``stats`` as the snapshot's typed ``loop``."""
    s = stats
    return LoopInfo(
        ticks=s.ticks, missed_deadlines=s.missed_deadlines, overruns=s.overruns,
        tick_errors=s.tick_errors, compute_p50_s=s.compute_p50_s,
        compute_p99_s=s.compute_p99_s, compute_max_s=s.compute_max_s,
        lateness_p50_s=s.lateness_p50_s, lateness_p99_s=s.lateness_p99_s,
        lateness_max_s=s.lateness_max_s,
    )  # fmt: skip
