"""The loop's and the ticker's per-tick shortcuts against the readable code they replaced.

Each reference below is the code as it was before the shortcut (kept here, in this
test, as the definition): the step times a tick simulates and the session's last
simulated time (``Ticker.steps_after``), the deadline a woken loop runs
(``LoopRunner.run``'s half-period shortcut, ``skipped_to``) and the fake clock's
``sleep_until``. Equal means bit for bit (``==`` on floats, ``tobytes`` on arrays).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from server.runtime import _ticker as ticker_module
from server.runtime._activity import BLANK_SCREEN, TickContext
from server.runtime._clock import FakeClock
from server.runtime._loop import LoopRunner, TickInfo, skipped_to
from server.runtime._ticker import Ticker

STEP_S = 1e-3


def _ticker() -> Ticker:
    return Ticker(
        step_s=STEP_S, steps_per_tick=4, max_catchup_ticks=25, publish_hz=60.0,
        scene_hz=30.0, offer_state=lambda topic, frame: None, offer_scene=None,
    )  # fmt: skip


def _reference_steps(t_s: float, n: int, t_sim_s: float) -> tuple[np.ndarray, float]:
    """The ticker's step times and the new ``t_sim_s`` as computed before (array first)."""
    steps = t_s + -STEP_S * np.arange(n - 1, -1, -1, dtype=np.float64)
    if steps[0] <= t_sim_s:  # never simulate a time already simulated (or a command's)
        steps = steps[steps > t_sim_s + 1e-9]
    if steps.shape[0]:
        t_sim_s = float(steps[-1])
    return steps, t_sim_s


def _new_steps(ticker: Ticker, t_s: float, n: int, t_sim_s: float) -> tuple[np.ndarray, float]:
    """What ``Ticker.tick`` does now: ``steps_after``, then ``t_sim_s = t_s`` if any."""
    steps = ticker.steps_after(t_s, n, t_sim_s)
    return steps, (t_s if steps.shape[0] else t_sim_s)


def _same(a: tuple[np.ndarray, float], b: tuple[np.ndarray, float]) -> bool:
    return a[0].tobytes() == b[0].tobytes() and a[0].shape == b[0].shape and a[1] == b[1]


@pytest.mark.parametrize("t_s", [0.0, -0.0, 0.004, 0.016, 3.141, 1234.567, 86_400.016, 1e6])
@pytest.mark.parametrize("n", [1, 4, 16, 100])
def test_steps_after_equals_the_reference_at_the_edges(t_s: float, n: int) -> None:
    ticker = _ticker()
    first = t_s - (n - 1) * STEP_S
    # a fresh session, a tick on time, a command's time inside the tick, exactly on a
    # step, within 1e-9 s of one, at the tick's own time and beyond it
    sims = [-1.0, first - STEP_S, first, first + 5e-10, first + 2e-9, t_s - STEP_S,
            t_s - 5e-10, t_s, t_s + 1.0, np.nextafter(first, -np.inf)]  # fmt: skip
    sims += [float(v) for v in t_s + -STEP_S * np.arange(n)]  # every step's time itself
    for t_sim in sims:
        assert _same(_new_steps(ticker, t_s, n, float(t_sim)), _reference_steps(t_s, n, t_sim))


@settings(deadline=None, max_examples=300)
@given(
    t_s=st.floats(min_value=-10.0, max_value=1e6, allow_nan=False),
    n=st.integers(min_value=1, max_value=64),
    back_s=st.floats(min_value=-1.0, max_value=0.2, allow_nan=False),
)
def test_steps_after_equals_the_reference(t_s: float, n: int, back_s: float) -> None:
    t_sim = t_s - back_s
    assert _same(_new_steps(_ticker(), t_s, n, t_sim), _reference_steps(t_s, n, t_sim))


# ----- the loop ------------------------------------------------------------------------


@pytest.mark.parametrize("t0_s", [0.0, 1000.0, 31_415.926, 2.5e6])
@pytest.mark.parametrize("period_s", [1e-3, 1 / 250, 1 / 62.5])
def test_a_wake_up_under_half_a_period_late_runs_its_own_deadline(
    t0_s: float, period_s: float
) -> None:
    rng = np.random.default_rng(7)
    for k in [0, 1, 2, 61, 62, 63, 10_000, 999_999, *rng.integers(0, 10**7, 40).tolist()]:
        deadline = t0_s + k * period_s
        for late in (-period_s, -1e-9, 0.0, 1e-9, 0.25 * period_s, 0.4999 * period_s):
            now = deadline + late
            if now - deadline < 0.5 * period_s:  # what the loop tests
                assert skipped_to(k, now, t0_s, period_s) == k


def _reference_infos(clock: FakeClock, rate_hz: float, n: int, compute: list[float]) -> list:
    """The loop's deadlines as computed before the shortcut (formula every tick)."""
    T = 1.0 / rate_hz
    t0 = clock.now()
    k, prev, out = 0, -1, []
    for i in range(n):
        deadline = t0 + k * T
        clock.sleep_until(deadline)
        now = clock.now()
        j = max(k, math.floor((now - t0) / T + 1e-9))
        out.append((j, t0 + j * T, now, j - prev))
        clock.advance(compute[i])
        prev, k = j, j + 1
    return out


@pytest.mark.parametrize("jitter_s", [0.0, 2e-3, 9e-3])
def test_loop_runs_the_reference_deadlines(jitter_s: float) -> None:
    rate_hz, n = 250.0, 3000
    rng = np.random.default_rng(3)
    # mostly quick ticks, some slower than a period, a few that skip deadlines
    compute = rng.choice(
        [0.0, 1e-3, 3.9e-3, 4.1e-3, 6e-3, 13e-3], n, p=[0.5, 0.2, 0.1, 0.1, 0.05, 0.05]
    )
    ref = _reference_infos(
        FakeClock(t0_s=777.0, jitter_s=jitter_s, seed=5), rate_hz, n, list(compute)
    )
    clock = FakeClock(t0_s=777.0, jitter_s=jitter_s, seed=5)
    got: list[tuple[int, float, float, int]] = []

    def tick(info: TickInfo) -> None:
        got.append((info.index, info.deadline_s, info.now_s, info.periods))
        clock.advance(float(compute[len(got) - 1]))

    loop = LoopRunner(rate_hz, tick, clock)
    loop.run(n)
    assert got == ref
    assert loop.missed_deadlines == sum(p - 1 for *_, p in ref)
    assert loop.missed_deadlines > 0  # the slow ticks did skip deadlines


# ----- the fake clock ------------------------------------------------------------------


class _ReferenceFakeClock(FakeClock):
    """``sleep_until`` as it was: one expression for the jittered and the plain clock."""

    def sleep_until(self, t_s: float) -> None:
        with self._lock:
            late = float(self._rng.uniform(0.0, self._jitter_s)) if self._jitter_s > 0 else 0.0
            self._t = max(self._t, t_s + late)


@pytest.mark.parametrize("jitter_s", [0.0, 1e-3])
def test_fake_clock_sleeps_as_the_reference(jitter_s: float) -> None:
    rng = np.random.default_rng(11)
    a, b = FakeClock(-0.0, jitter_s, seed=2), _ReferenceFakeClock(-0.0, jitter_s, seed=2)
    targets = [-0.0, 0.0, -1.0, *rng.uniform(-1.0, 50.0, 500).tolist(), 50.0, 50.0]
    for i, t in enumerate(targets):
        a.sleep_until(t)
        b.sleep_until(t)
        if i % 7 == 0:
            a.advance(1e-3)
            b.advance(1e-3)
        assert a.now() == b.now() and math.copysign(1.0, a.now()) == math.copysign(1.0, b.now())


def test_fake_clock_wakes_at_positive_zero_as_the_reference() -> None:
    """``max(now, t_s + 0.0)`` stored +0.0 for a wake-up at -0.0; so does the shortcut."""
    a, b = FakeClock(-1.0), _ReferenceFakeClock(-1.0)
    a.sleep_until(-0.0)
    b.sleep_until(-0.0)
    assert a.now() == b.now() == 0.0
    assert math.copysign(1.0, a.now()) == math.copysign(1.0, b.now()) == 1.0


# ----- the tick's context --------------------------------------------------------------


def test_the_tick_context_equals_the_named_tuple_constructor() -> None:
    """``Ticker.tick`` builds its ``TickContext`` with ``tuple.__new__``; the reference is
    the constructor ``TickContext(t_s, step_t_s, rows_raw, rows_norm, fe, session)``."""
    seen: list[TickContext] = []

    class _Faults:
        def record(self, kind: str, t_s: float, detail: str) -> None:
            raise AssertionError(f"{kind}: {detail}")

    class _Session:
        clock_t0_s, t_offset_s, t_sim_s = 0.0, 0.25, 0.0
        frontend = None
        faults = _Faults()

        def time(self, t_loop_s: float) -> float:
            return t_loop_s - self.clock_t0_s + self.t_offset_s

        def maybe_flush(self, t_s: float) -> None:
            pass

    class _Runner:
        session = _Session()
        phase = "block"

        def on_tick(self, ctx: TickContext) -> None:
            seen.append(ctx)

        def screen(self) -> tuple:
            return BLANK_SCREEN

    ticker = _ticker()
    ticker.frames_on_demand()
    runner = _Runner()
    ticker.tick(runner, TickInfo(3, 0.012, 0.012, 1))  # type: ignore[arg-type]
    (ctx,) = seen
    t = 0.012 + 0.25
    rows = ticker_module._EMPTY  # the ticker's rows without a front end
    ref = TickContext(t, ctx.step_t_s, rows, None, None, runner.session)  # type: ignore[arg-type]
    assert type(ctx) is TickContext
    assert ctx == ref and ctx._fields == ref._fields
    assert ctx.t_s == t and ctx.session is runner.session and ctx.fe is None
    assert ctx.step_t_s.tobytes() == (t + -STEP_S * np.arange(3, -1, -1.0)).tobytes()
