"""The reaching policy (``_policy``) as compiled scalar code on preallocated arrays.

The same decisions, in the same order, with the same floating-point expressions as
:class:`~server.participants._policy.ReachingPolicy` (which stays the readable
reference; ``tests/participants/test_policy_kernel.py`` demands equal intents,
co-contraction and decisions at every tick). The functions are ``register_jitable``:
compiled inline into the source's per-read kernel (``_reach_kernel``).

Arrays (float64 unless noted):

- ``SP`` (N_SP,): the strategy and geometry (indices ``SP_*``, :func:`strategy_params`).
- ``PS`` (N_PS,): the float state: the current submovement (start [s], duration [s],
  coefficients c0..c5, target [rad]), goal [rad], time ready [s], co-contraction
  [drive], pushing time [s], last observation time [s], last intent [rad].
- ``PI`` (N_PI,) int64: flags and counters: goal set, fresh goal, last time set,
  submovements planned; the screen history's ring counters; the normal-number buffer's
  read index and fill.
- ``ring`` (cap, N_RING): the screen history, one row per observation (time [s],
  cursor [rad], target [rad], intent at that time [rad], cursor shown, target shown).
  Rows ``head <= i < mid`` (counters modulo ``cap``) are what the participant has
  seen (the ``_seen`` deque of the reference), ``mid <= i < tail`` what it has not
  seen yet (``_pending``): seeing a row is moving ``mid`` on, never a copy.
- ``zbuf`` (m,): unit normal numbers of the policy's Generator, drawn ahead in blocks
  and consumed in order (a block equals the scalar and size-2 draws of the reference,
  number for number: numpy fills arrays element by element).

Python's ``min``/``max`` of two floats are written out as the comparisons they make
(``max(a, b)`` is ``b`` only if ``b > a``), so ties and signed zeros go the same way.
"""

from __future__ import annotations

import math

import numpy as np
from numba.extending import register_jitable

from ._strategy import ReachingStrategy

HOLD_S = 1e-9  # the duration of a hold (``_minjerk.hold``)

(SP_VD, SP_REACT, SP_REACT_SD, SP_GAIN, SP_EPN, SP_EPN_RAD, SP_DUR_BASE, SP_DUR_PER_RAD,
 SP_DUR_SD, SP_CORR_FRAC, SP_REFRACT, SP_SETTLE_SPEED, SP_SETTLE_WIN, SP_MAX_WAIT,
 SP_BASE_CC, SP_ADAPTS, SP_ADAPT_ERR, SP_PUSH, SP_ADAPT_AFTER, SP_ADAPT_RATE, SP_MAX_CC,
 SP_RELAX, SP_CONTACT, SP_START, SP_LO, SP_HI) = range(26)  # fmt: skip
N_SP = 26

PS_T0, PS_DUR, PS_C0, PS_TARGET = 0, 1, 2, 8  # submovement: c0..c5 at PS_C0 .. PS_C0 + 5
PS_GOAL, PS_T_READY, PS_C, PS_T_PUSH, PS_T_LAST, PS_Q_INT = 9, 10, 11, 12, 13, 14
N_PS = 15

PI_HAS_GOAL, PI_FRESH, PI_HAS_T_LAST, PI_N_SUB = 0, 1, 2, 3
PI_HEAD, PI_MID, PI_TAIL, PI_ZI, PI_ZN = 4, 5, 6, 7, 8
N_PI = 9

R_T, R_CURSOR, R_TARGET, R_QINT, R_CURSOR_SHOWN, R_TARGET_SHOWN = 0, 1, 2, 3, 4, 5
N_RING = 6

MAX_DRAWS_PER_TICK = 3  # a new goal's reaction time (1) and a submovement's plan (2)


def strategy_params(
    s: ReachingStrategy, contact_rad: float, start_rad: float, limits_rad: tuple[float, float]
) -> np.ndarray:
    """The parameter vector SP (N_SP,) of strategy ``s`` and the screen's geometry [rad]."""
    p = [
        s.visual_delay_s, s.reaction_s, s.reaction_sd_s, s.primary_gain, s.endpoint_noise,
        s.endpoint_noise_rad, s.duration_base_s, s.duration_per_rad_s, s.duration_sd,
        s.correction_fraction, s.refractory_s, s.settle_speed_rad_s, s.settle_window_s,
        s.max_wait_s, s.baseline_cocontraction, 1.0 if s.adapts_impedance else 0.0,
        s.adapt_error_rad, s.push_rad, s.adapt_after_s, s.adapt_rate_per_s,
        s.max_cocontraction, s.relax_rate_per_s, contact_rad, start_rad,
        limits_rad[0], limits_rad[1],
    ]  # fmt: skip
    out = np.asarray([float(v) for v in p], dtype=np.float64)
    assert out.shape == (N_SP,)
    return out


@register_jitable
def sub_at(PS: np.ndarray, t_s: float) -> tuple[float, float, float]:
    """(position [rad], velocity [rad/s], acceleration [rad/s²]) of the submovement in PS
    at ``t_s`` (``Submovement.at``, the same Horner forms)."""
    s = t_s - PS[PS_T0]
    c0, c1, c2 = PS[PS_C0], PS[PS_C0 + 1], PS[PS_C0 + 2]
    c3, c4, c5 = PS[PS_C0 + 3], PS[PS_C0 + 4], PS[PS_C0 + 5]
    if s <= 0.0:
        return c0, 0.0, 0.0
    if s >= PS[PS_DUR]:
        return PS[PS_TARGET], 0.0, 0.0
    q = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
    dq = c1 + s * (2.0 * c2 + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5)))
    ddq = 2.0 * c2 + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5))
    return q, dq, ddq


@register_jitable
def set_submovement(
    PS: np.ndarray, t0_s: float, duration_s: float, c0: float, c1: float, c2: float,
    c3: float, c4: float, c5: float, target_rad: float,
) -> None:  # fmt: skip
    """Write a submovement (start [s], duration [s], c0..c5, target [rad]) into PS."""
    PS[PS_T0], PS[PS_DUR], PS[PS_TARGET] = t0_s, duration_s, target_rad
    PS[PS_C0], PS[PS_C0 + 1], PS[PS_C0 + 2] = c0, c1, c2
    PS[PS_C0 + 3], PS[PS_C0 + 4], PS[PS_C0 + 5] = c3, c4, c5


@register_jitable
def plan_into(
    PS: np.ndarray, t0_s: float, T: float, p0: float, v0: float, a0: float, p1: float
) -> None:
    """``_minjerk.plan_submovement`` into PS. ``T**n`` is libm's pow, as CPython's float
    power calls it (numba's ``**`` by an integer multiplies: other last bits)."""
    d = p1 - p0
    c3 = (20.0 * d - 12.0 * v0 * T - 3.0 * a0 * T * T) / (2.0 * math.pow(T, 3.0))
    c4 = (-30.0 * d + 16.0 * v0 * T + 3.0 * a0 * T * T) / (2.0 * math.pow(T, 4.0))
    c5 = (12.0 * d - 6.0 * v0 * T - a0 * T * T) / (2.0 * math.pow(T, 5.0))
    set_submovement(PS, t0_s, T, p0, v0, 0.5 * a0, c3, c4, c5, p1)


@register_jitable
def policy_init(PS: np.ndarray, PI: np.ndarray, SP: np.ndarray, t0_s: float, q0_rad: float) -> None:
    """The state of a new policy holding ``q0_rad`` from ``t0_s``."""
    PS[:] = 0.0
    PI[:] = 0
    set_submovement(PS, t0_s, HOLD_S, q0_rad, 0.0, 0.0, 0.0, 0.0, 0.0, q0_rad)
    PS[PS_T_READY] = math.inf
    PS[PS_C] = SP[SP_BASE_CC]
    PS[PS_Q_INT] = q0_rad


@register_jitable
def policy_reset(PS: np.ndarray, PI: np.ndarray, t_s: float, q_rad: float) -> None:
    """``ReachingPolicy.reset``: hold ``q_rad`` from ``t_s``, forget the screen."""
    set_submovement(PS, t_s, HOLD_S, q_rad, 0.0, 0.0, 0.0, 0.0, 0.0, q_rad)
    PI[PI_HEAD] = PI[PI_TAIL]
    PI[PI_MID] = PI[PI_TAIL]
    PI[PI_HAS_GOAL], PI[PI_FRESH] = 0, 0
    PS[PS_T_READY] = math.inf


@register_jitable
def _draw(PI: np.ndarray, zbuf: np.ndarray) -> float:
    z = float(zbuf[PI[PI_ZI]])
    PI[PI_ZI] += 1
    return z


@register_jitable
def _settled(SP: np.ndarray, PI: np.ndarray, ring: np.ndarray) -> bool:
    """``ReachingPolicy._settled``: the seen cursor's range over the window is small."""
    cap = ring.shape[0]
    head, last = PI[PI_HEAD], PI[PI_MID] - 1
    if ring[last % cap, R_T] - ring[head % cap, R_T] < SP[SP_SETTLE_WIN] - 1e-9:
        return False
    # One pass instead of the reference's two (hidden anywhere, then the range): both
    # only ever answer False early, and the range can only grow as rows are added
    # (hi only up, lo only down, and rounding is monotone), so stopping as soon as it
    # exceeds the limit gives the same answer.
    # Python's max()/min() of a list: start at the first, take a later one only if it
    # compares greater/less (so even a NaN goes the way it goes there).
    limit = SP[SP_SETTLE_SPEED] * SP[SP_SETTLE_WIN]
    if ring[head % cap, R_CURSOR_SHOWN] == 0.0:
        return False  # the cursor was hidden within the window
    hi = lo = ring[head % cap, R_CURSOR]
    for i in range(head + 1, last + 1):
        r = i % cap
        if ring[r, R_CURSOR_SHOWN] == 0.0:
            return False
        c = ring[r, R_CURSOR]
        if c > hi:
            hi = c
        if c < lo:
            lo = c
        if hi - lo > limit:
            return False
    return bool(hi - lo <= limit)


@register_jitable
def _adapt(
    SP: np.ndarray, PS: np.ndarray, dt: float, goal: float, cursor: float, q_now: float,
    shown: bool,
) -> None:  # fmt: skip
    """``ReachingPolicy._adapt``: co-contract while pushing against a stuck cursor."""
    if SP[SP_ADAPTS] == 0.0:
        return
    towards = 1.0 if goal >= cursor else -1.0
    pushing = towards * (q_now - cursor) > SP[SP_PUSH]
    if shown and abs(goal - cursor) > SP[SP_ADAPT_ERR] and pushing:
        PS[PS_T_PUSH] += dt
        if PS[PS_T_PUSH] >= SP[SP_ADAPT_AFTER]:
            c = PS[PS_C] + SP[SP_ADAPT_RATE] * dt
            PS[PS_C] = c if c < SP[SP_MAX_CC] else SP[SP_MAX_CC]  # min(max_cc, c)
    else:
        PS[PS_T_PUSH] = 0.0
        if not shown:
            c = PS[PS_C] - SP[SP_RELAX] * dt
            PS[PS_C] = c if c > SP[SP_BASE_CC] else SP[SP_BASE_CC]  # max(base, c)


@register_jitable
def _plan(
    SP: np.ndarray, PS: np.ndarray, PI: np.ndarray, zbuf: np.ndarray, t_s: float,
    err: float, q: float, dq: float, ddq: float,
) -> None:  # fmt: skip
    """``ReachingPolicy._plan``: a submovement of the (noisy) error from the current state."""
    amp = err * (SP[SP_GAIN] if PI[PI_FRESH] != 0 else 1.0)
    z0 = _draw(PI, zbuf)
    z1 = _draw(PI, zbuf)
    amp += (SP[SP_EPN] * abs(amp) + SP[SP_EPN_RAD]) * z0
    dur = (SP[SP_DUR_BASE] + SP[SP_DUR_PER_RAD] * abs(amp)) * math.exp(SP[SP_DUR_SD] * z1)
    if not dur > 0:
        raise ValueError("duration_s: must be > 0")
    end = q + amp
    if SP[SP_LO] > end:
        end = SP[SP_LO]
    if SP[SP_HI] < end:
        end = SP[SP_HI]
    plan_into(PS, t_s, dur, q, dq, ddq, end)
    PI[PI_FRESH] = 0
    PI[PI_N_SUB] += 1


@register_jitable
def policy_observe(
    SP: np.ndarray, PS: np.ndarray, PI: np.ndarray, ring: np.ndarray, zbuf: np.ndarray,
    t_s: float, cursor: float, cursor_shown: bool, target: float, target_shown: bool,
) -> None:  # fmt: skip
    """``ReachingPolicy.observe`` of the screen at ``t_s`` (cursor/target [rad], each with
    whether it is shown). The caller guarantees a free ring row and
    ``MAX_DRAWS_PER_TICK`` unread numbers in ``zbuf``."""
    cap = ring.shape[0]
    dt = 0.0
    if PI[PI_HAS_T_LAST] != 0:
        d = t_s - PS[PS_T_LAST]
        if d > 0.0:  # max(0.0, d)
            dt = d
    PS[PS_T_LAST] = t_s
    PI[PI_HAS_T_LAST] = 1
    r = PI[PI_TAIL] % cap
    ring[r, R_T], ring[r, R_CURSOR], ring[r, R_TARGET] = t_s, cursor, target
    ring[r, R_QINT] = sub_at(PS, t_s)[0]
    ring[r, R_CURSOR_SHOWN] = 1.0 if cursor_shown else 0.0
    ring[r, R_TARGET_SHOWN] = 1.0 if target_shown else 0.0
    PI[PI_TAIL] += 1
    vd = SP[SP_VD]
    while PI[PI_MID] < PI[PI_TAIL] and ring[PI[PI_MID] % cap, R_T] <= t_s - vd + 1e-12:
        PI[PI_MID] += 1
    if PI[PI_MID] == PI[PI_HEAD]:
        return  # nothing seen yet
    last = (PI[PI_MID] - 1) % cap
    while (
        PI[PI_MID] - PI[PI_HEAD] > 2
        and ring[(PI[PI_HEAD] + 1) % cap, R_T] <= ring[last, R_T] - SP[SP_SETTLE_WIN]
    ):
        PI[PI_HEAD] += 1
    if ring[last, R_CURSOR_SHOWN] == 0.0:
        return
    c_seen, q_int_seen = ring[last, R_CURSOR], ring[last, R_QINT]
    shown = ring[last, R_TARGET_SHOWN] != 0.0
    goal = ring[last, R_TARGET] if shown else SP[SP_START]
    if PI[PI_HAS_GOAL] == 0 or goal != PS[PS_GOAL]:
        PS[PS_GOAL], PI[PI_HAS_GOAL], PI[PI_FRESH] = goal, 1, 1
        wait = SP[SP_REACT] + SP[SP_REACT_SD] * _draw(PI, zbuf)
        PS[PS_T_READY] = t_s + (wait if wait > 0.0 else 0.0)  # max(0.0, wait)
    q_now, dq_now, ddq_now = sub_at(PS, t_s)
    _adapt(SP, PS, dt, goal, c_seen, q_now, shown)
    if t_s < PS[PS_T_READY]:
        return
    err = goal - (c_seen + q_now - q_int_seen)
    tol = SP[SP_CORR_FRAC] * SP[SP_CONTACT]
    if PI[PI_FRESH] != 0 and abs(err) <= tol:
        PI[PI_FRESH] = 0  # already there: nothing to do
        return
    if PI[PI_FRESH] == 0:
        t_end = PS[PS_T0] + PS[PS_DUR]
        if t_s < t_end + SP[SP_REFRACT]:
            return
        if abs(err) <= tol:
            return
        if not _settled(SP, PI, ring) and t_s < t_end + SP[SP_MAX_WAIT]:
            return
    _plan(SP, PS, PI, zbuf, t_s, err, q_now, dq_now, ddq_now)
