"""The trial loop by compiled stretches against the per-step reference (issue 15).

The same block of reaching trials runs twice over the same inputs, once through
``reference_steps`` (``Trials.stretches = False``) and once by stretches, with the real
controllers of method M (the compiled kernel) and B (the MLP and PD law): a simulated
participant who follows the screen, trial starts, successes, near misses, timeouts,
the force field on and off, a pause, a lost source (the running trial aborted and
repeated) and ticks of irregular lengths across the row buffer's flushes. Everything
the session is handed must be identical: each batch of ``state`` rows (bit for bit, the
NaN included), every event with its time, each trial's start and row, the faults.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from server.control import ForceField, PdGains
from server.intent import BController, BModel, build_m_model
from server.intent._mlp import MlpWeights
from server.kernels import MController
from server.protocol import Channels
from server.runtime._act_trials import Trials
from server.runtime._activity import TickContext
from server.runtime._faults import FaultLog
from server.runtime._session import LiveSession
from server.task import ReachingConfig, TrialsStep

EXT, FLEX = 3, 7  # 0-based feature columns (the protocol's channels 4 and 8)
# Targets [rad]: two reachable ones, one beyond the joint's reach (a timeout), and one
# reached through the participant's deliberate overshoot (near misses first).
TARGETS = (0.30, -0.25, 1.55, 0.18)
CONFIG = ReachingConfig(
    targets_rad=TARGETS,
    px_per_rad=2.0 * 180.0 / math.pi,  # 2 px/deg: the window is +-7 deg
    dwell_s=0.5,
    timeout_s=3.0,
    rest_s=0.3,
    start_tolerance_rad=0.06,
    start_hold_s=0.2,
    rest_max_s=1.5,
)


class _Writer:
    """Records what the session hands to storage, in order (arrays as bytes)."""

    def __init__(self) -> None:
        self.log: list[Any] = []

    def append_rows(self, batches: list[tuple[str, np.ndarray, np.ndarray]]) -> bool:
        for stream, t_s, rows in batches:
            self.log.append(("samples", stream, t_s.tobytes(), rows.tobytes()))
        return True

    def append_event(self, kind: str, t_s: Any, **kw: Any) -> None:
        self.log.append(("event", kind, t_s, repr(sorted(kw.items()))))

    def start_trial(self, *args: Any, **kw: Any) -> None:
        self.log.append(("start_trial", args, repr(sorted(kw.items()))))

    def end_trial(self, trial: Any) -> None:
        self.log.append(("end_trial", repr(trial)))

    def block_progress(self, progress: Any) -> None:
        self.log.append(("block_progress", repr(progress)))


def _session(published: list[Any]) -> LiveSession:
    store = SimpleNamespace(session_id="S1", participant_code="P01")
    s = LiveSession(
        store,  # type: ignore[arg-type]
        _Writer(),  # type: ignore[arg-type]
        SimpleNamespace(name="test"),  # type: ignore[arg-type]
        SimpleNamespace(),  # type: ignore[arg-type]
        clock_t0_s=0.0,
        t_offset_s=0.0,
        publish=lambda topic, payload: published.append((topic, repr(payload))),
        faults=FaultLog(report=lambda ev: published.append(("fault", repr(ev)))),
        n_channels=8,
    )
    s.virtual_participant = True  # it presses Ready and acknowledges the task itself
    s.frontend = SimpleNamespace(source=SimpleNamespace(state=SimpleNamespace(value="streaming")))
    return s


def _b_controller() -> BController:
    """B with a linear MLP: q_r = 2 (u_flex - u_ext) (illustrative weights, not trained)."""
    w = np.zeros((8, 1))
    w[FLEX, 0], w[EXT, 0] = 2.0, -2.0
    mlp = MlpWeights(
        weights=(w,), biases=(np.zeros(1),), activation="identity",
        x_mean=np.zeros(8), x_scale=np.ones(8), y_mean=0.0, y_scale=1.0, n_lags=1,
    )  # fmt: skip
    return BController(BModel(mlp=mlp, gains=PdGains(), joint=build_m_model().joint))


_M_MODEL = None


def _m_controller() -> MController:
    global _M_MODEL
    if _M_MODEL is None:
        _M_MODEL = build_m_model()
    return MController(_M_MODEL, extensor=EXT, flexor=FLEX)


class _Hand:
    """Follows the screen: an integral controller of the flexor-extensor difference
    towards the target (or the start while none shows), with a wobble on the fourth
    target that makes the cursor leave it before it dwells long enough."""

    def __init__(self, gain: float) -> None:
        self.gain = gain
        self.d = 0.0

    def row(self, t_s: float, tr: Trials) -> np.ndarray:
        cursor, target, _, _ = tr.screen()
        goal = CONFIG.start_rad if target is None else target
        if target is not None and target == TARGETS[3] and tr.task.state.entries < 3:
            goal = target + 0.2 * math.sin(2.0 * math.pi * 1.5 * t_s)
        if cursor is not None:
            self.d = min(max(self.d + self.gain * (goal - cursor), -0.45), 0.45)
        row = np.full(8, 0.05)
        row[FLEX], row[EXT] = 0.5 + self.d, 0.5 - self.d
        return row


def _steps(n0: int, n: int) -> np.ndarray:
    """Step times [s] of a tick of ``n`` steps after step ``n0``, as the ticker makes
    them (the deadline minus whole steps)."""
    t = (n0 + n) * 1e-3
    return t - 1e-3 * np.arange(n - 1, -1, -1, dtype=np.float64)


def _run(
    make: Any, gain: float, field: np.ndarray | None, stretches: bool
) -> tuple[list[Any], list[int], int]:
    """The block's record (storage's calls in order, then what was published, the
    results and the controller's final state), the stretches' counts, the steps."""
    published: list[Any] = []
    s = _session(published)
    step = TrialsStep(
        index=3, block_index=1, block_name="B1", block_kind="test", method="M",
        first_trial=0, target_indices=(0, 1, 2, 3, 0, 3, 1), block_trials=7,
        force_field=field is not None, first_of_block=True,
    )  # fmt: skip
    ctrl = make()
    stretched = [0, 0]  # stretches run, the steps they took
    if stretches:
        inner = ctrl.run_stretch

        def counting(*args: Any) -> Any:
            k, status, sig = inner(*args)
            stretched[0] += 1
            stretched[1] += k
            return k, status, sig

        ctrl.run_stretch = counting
    tr = Trials(
        step, CONFIG, ctrl, field_vector=field, instructions="reach",
        channels=Channels(extensor=EXT + 1, flexor=FLEX + 1),
    )  # fmt: skip
    tr.stretches = stretches
    tr.start(0.0, s)
    hand = _Hand(gain)
    rng = np.random.default_rng(3)  # tick lengths (the same in both runs)
    n0, next_row_s = 0, 0.04
    source = s.frontend.source.state
    while not tr.done and n0 < 60_000:
        n = int(rng.choice([16, 16, 16, 1, 7, 40, 33]))
        steps = _steps(n0, n)
        t = float(steps[-1])
        rows = []
        while next_row_s <= t:  # a feature window every 40 ms
            rows.append(hand.row(next_row_s, tr))
            next_row_s += 0.04
        t_cmd = n0 * 1e-3  # commands act at the last simulated step, as the engine's do
        if 9.0 <= t_cmd < 9.5 and not tr.paused:
            tr.pause(t_cmd, s)
        if t_cmd >= 10.2 and tr.paused and source.value == "streaming":
            tr.resume(t_cmd, s)
        source.value = "lost" if 14.0 <= t < 14.6 else "streaming"
        s.last_tick_compute_s = 1e-4 * (n0 % 7)
        ctx = TickContext(
            t_s=t, step_t_s=steps, rows_raw=np.zeros((len(rows), 8)),
            rows_norm=np.array(rows) if rows else None, fe=None, session=s,
        )  # fmt: skip
        try:  # as the ticker does: an activity's exception is a fault, the loop goes on
            tr.on_tick(ctx)
        except Exception as exc:
            s.faults.record("activity", t, f"{type(exc).__name__}: {exc}")
        s.maybe_flush(t)
        n0 += n
    s.flush_rows()
    state = getattr(ctrl, "state", None)
    final = state.tobytes() if isinstance(state, np.ndarray) else repr(state)
    log = [*s.writer.log, *published, ("results", repr(tr.results)), ("final", final)]  # type: ignore[attr-defined]
    log.append(("task", repr(tr.task.settled())))  # the task's state, its clock included
    return log, stretched, n0


FIELD = ForceField(magnitude_nm=3.0, half_width_rad=math.radians(10.0), ramp_rad=math.radians(2.0))


@pytest.mark.parametrize("method", ["M", "B"])
@pytest.mark.parametrize("with_field", [False, True], ids=["free", "field"])
def test_stretches_equal_the_per_step_reference(method: str, with_field: bool) -> None:
    make, gain = (_m_controller, 0.002) if method == "M" else (_b_controller, 0.02)
    field = FIELD.as_array() if with_field else None
    ref, _, n_steps = _run(make, gain, field, stretches=False)
    fast, (n_stretches, n_stretched), _ = _run(make, gain, field, stretches=True)
    # The fast run took its stretches: every step but the paused ones (7 %) and those
    # that need Python (trial starts, the first step of a rest), in far fewer calls.
    assert n_stretched > 0.9 * n_steps and n_stretches < n_steps / 8, (n_stretches, n_stretched)
    kinds = [e[1] for e in ref if e[0] == "event"]
    # The run covers what it claims (else the comparison proves little).
    assert {"success", "timeout", "near_miss", "trial_aborted", "paused", "resumed"} <= set(
        kinds
    ), sorted(set(kinds))
    if with_field:
        assert {"field_on", "field_off"} <= set(kinds)
    assert len(fast) == len(ref)
    for i, (a, b) in enumerate(zip(ref, fast, strict=True)):
        assert a == b, f"item {i}: {str(a)[:300]} != {str(b)[:300]}"
