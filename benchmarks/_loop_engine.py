"""The engine under test of ``bench loop``: its controller and model, the engine (in
this process or in the engine process), the block it runs and the loop's figures.

The functions ``make_engine``, ``_start_block``, ``_reset`` and ``_summary`` also run
in the engine process, which imports this module by name (``_loop_engine:...``): the
benchmarks folder is on ``sys.path`` there too (``spawn`` copies it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
WARMUP_S = 3.0


# ----- the controller under test ------------------------------------------------------


def controller_factory(model: dict) -> Any:
    """The live controllers the server uses (method M compiled, method B)."""
    from server.modelfile import make_controller

    return make_controller(model)


def _untrained_m_model() -> dict[str, Any]:
    """A model file of method M with the untrained default MTUs (what training returns,
    minus the fit): the loop's cost does not depend on the parameter values."""
    from server.intent import MConfig

    return {
        "method": "M",
        "config": MConfig().model_dump(mode="json"),
        "channels": [3, 7],
        "normalizer": {"max_per_channel": [25.0] * 8},
    }


# ----- the engine and its block -------------------------------------------------------


def make_engine(config: Any, data_root: Any, publisher: Any, scene: Any = None) -> Any:
    """The engine under test (also the factory of the engine process)."""
    from server.runtime import Engine, MonotonicClock

    return Engine(
        config, data_root, publisher, MonotonicClock(), scene, controller_factory=controller_factory
    )


def _reset(engine: Any) -> None:
    with engine.exclusive():
        engine.ticker.slow_ticks.clear()
        engine.loop.reset_stats()
        engine.runner.session.frontend.read_compute.reset()
        engine.gc.reset()


class _Ops:
    """The benchmark's handle on the engine, in this process or in the engine process."""

    def __init__(self, engine: Any, child: bool) -> None:
        self.engine = engine
        self.child = child

    def _do(self, name: str) -> Any:
        if self.child:
            return self.engine.call(f"_loop_engine:{name}")
        return globals()[name](self.engine)

    def start_block(self) -> None:
        self._do("_start_block")

    def reset(self) -> None:
        self._do("_reset")

    def summary(self) -> dict[str, Any]:
        return self._do("_summary")


def build_engine(
    data_dir: Path,
    publisher: Any,
    tick_hz: float,
    rt: int | None,
    child: bool,
    cpus: list[int] | None = None,
) -> tuple[Any, _Ops]:
    """The engine as ``serve`` builds it for ``engine_mode`` process (``child``, pinned to
    ``cpus``) or inline, with the benchmark's controller factory."""
    from server.runtime import EngineConfig, EngineProcess

    cfg = EngineConfig(protocols_dir=REPO / "protocols", tick_hz=tick_hz, realtime_priority=rt)
    if child:
        engine = EngineProcess(
            cfg, data_dir, publisher, factory="_loop_engine:make_engine", cpus=cpus
        )
    else:
        engine = make_engine(cfg, data_dir, publisher)
    return engine, _Ops(engine, child)


def _start_block(engine: Any) -> None:
    """Demo session, synthetic source, a normaliser and models put in place (what
    calibration and training would produce), then the M free-space block (index 1)."""
    from server.features import Normalizer
    from server.runtime import Role, parse_command

    def cmd(role: Any = Role.CLINICIAN, **data: Any) -> None:
        res = engine.handle(parse_command(data), role)
        if not res.ok:
            raise RuntimeError(f"{data['type']}: {res.message}")

    cmd(type="create_session", participant_code="BENCH", protocol="demo.toml")
    cmd(type="select_source", kind="synthetic", settings={"period_s": 4.0, "level": 0.5})
    s = engine.runner.session
    with engine.exclusive():
        s.normalizer = Normalizer(max_per_channel=(25.0,) * 8)
        s.models.update({"M": _untrained_m_model()})
    cmd(type="start_block", index=1)
    cmd(role=Role.PARTICIPANT, type="ready")
    cmd(role=Role.PARTICIPANT, type="task_shown")  # as the task page does: trials start


def _summary(engine: Any) -> dict[str, Any]:
    st = engine.loop.stats()
    fe = engine.runner.session.frontend
    t_end = engine.clock.now()
    misses = [
        f"{t - t_end:+.2f}s late {late * 1e3:.1f}ms" for t, late, _ in engine.loop.recent_misses
    ]
    slow = [
        f"fe {a * 1e3:.2f}/act {b * 1e3:.2f}/pub {c * 1e3:.2f} ms"
        for _, a, b, c, _, _ in list(engine.ticker.slow_ticks)[-6:]
    ]
    return {
        "slow_ticks": slow,
        "misses": misses[-8:],
        "realtime": engine.loop.realtime,
        "reader_p99_ms": fe.read_compute.percentile(99) * 1e3,
        "reader_p50_ms": fe.read_compute.percentile(50) * 1e3,
        "ticks": st.ticks,
        "compute_p50_ms": st.compute_p50_s * 1e3,
        "compute_p99_ms": st.compute_p99_s * 1e3,
        "compute_max_ms": st.compute_max_s * 1e3,
        "lateness_p50_ms": st.lateness_p50_s * 1e3,
        "lateness_p99_ms": st.lateness_p99_s * 1e3,
        "lateness_max_ms": st.lateness_max_s * 1e3,
        "missed": st.missed_deadlines,
        "overruns": st.overruns,
        "tick_errors": st.tick_errors,
        "faults": engine.faults.counts(),
        "publish": engine.pump.counters(),
        "gc": engine.gc.summary(),
    }
