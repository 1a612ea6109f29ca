"""A stretch written out in Python with the controller's own ``step``: the reference
that ``run_stretch`` (M's and B's compiled stretches) must equal bit for bit, and a
driver that runs both over the same inputs, stretch after stretch."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from server.control import force_field_torque_nm
from server.intent import stretch as sx

N_COLS = 14  # a row wider than the signals, with columns the stretch leaves as they are
COLS = np.array([12, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9], dtype=np.int64)  # S_* -> column


def reference_time_stop(tt: float, prev_tt: float, watch: np.ndarray) -> bool:
    """The time rules of ``server.intent.stretch`` written out: a refused time, or a
    group of clauses all of which hold."""
    if not math.isfinite(tt) or tt < prev_tt:
        return True
    closed, group = [], []  # the groups an ``end`` closed; the one being read
    for k in range(int(watch[sx.W_N_CLAUSES])):
        ref, thr, clamp, end = watch[sx.W_CLAUSES + sx.CLAUSE_SIZE * k :][: sx.CLAUSE_SIZE]
        v = max(0.0, tt - ref) if clamp else tt - ref
        group.append(bool(v >= thr))
        if end:
            closed.append(all(group))
            group = []
    return any(closed)


def reference_stretch(
    ctrl: Any,
    n: int,
    q_f_prev: float,
    watch: np.ndarray,
    field: np.ndarray,
    rows: np.ndarray,
    template: np.ndarray,
    n_sig: int,
    t: np.ndarray,
    t_rows: np.ndarray,
) -> tuple[int, int, Any]:
    """What ``run_stretch`` does, with ``ctrl.step``; (k, status, last signals)."""
    sig = None
    prev_tt = watch[sx.W_T_LAST]
    for j in range(n):
        if n_sig < sx.N_SIG:  # B: the per-step path raises on an infinite angle
            st = ctrl.state
            values = (st.q_r_rad, st.dq_r_rad_s, st.q_f_rad, st.dq_f_rad_s, q_f_prev)
            if not all(math.isfinite(v) for v in values):
                return j, sx.BAIL, sig
        tau = 0.0
        if watch[sx.W_USE_FIELD]:
            tau = force_field_torque_nm(
                q_f_prev, watch[sx.W_TARGET_RAD], watch[sx.W_START_RAD], field
            )
        sig = ctrl.step(tau)
        q_f = sig.q_f_rad
        stop = False
        if watch[sx.W_TASK]:
            tt = t[j] - watch[sx.W_PAUSED_S]
            stop = reference_time_stop(tt, prev_tt, watch)
            prev_tt = tt
            inside = abs(q_f - watch[sx.W_CENTRE_RAD]) * watch[sx.W_SCALE] <= watch[sx.W_LIMIT]
            stop = stop or not math.isfinite(q_f)
            stop = stop or (bool(watch[sx.W_WINDOW]) and inside != bool(watch[sx.W_INSIDE]))
            field_on = tau != 0.0
            stop = stop or (
                bool(watch[sx.W_FIELD_WATCH]) and field_on != bool(watch[sx.W_FIELD_ON])
            )
        if stop:
            return j + 1, sx.STOP, sig
        a = tuple(sig.activations) or (math.nan, math.nan)
        values = (sig.q_r_rad, sig.dq_r_rad_s, q_f, sig.dq_f_rad_s, sig.tau_r_nm, sig.tau_f_nm,
                  tau, sig.k_nm_rad, sig.d_nm_s_rad, *a)  # fmt: skip
        rows[j] = template
        for i in range(n_sig):
            rows[j, COLS[i]] = values[i]
        t_rows[j] = t[j]
        q_f_prev = q_f
    return n, sx.DONE, sig


def compare_stretches(
    make: Any, feed: Any, field: np.ndarray, n_sig: int, steps: int, seed: int
) -> dict[int, int]:
    """Run two controllers from ``make()`` over the same ``steps``: one by
    ``run_stretch``, one by ``reference_stretch``, stretches of random lengths and watch
    windows; ``feed(ctrl, i)`` gives both the same features every 40 steps. Asserts equal
    returns, rows, signals; returns how many stretches ended with each status."""
    fast, ref = make(), make()
    rng = np.random.default_rng(seed)
    template = np.full(N_COLS, np.nan)
    template[10:12] = (7.0, -1.0)  # task columns a stretch copies
    watch = np.zeros(sx.N_WATCH)
    q_prev_fast = q_prev_ref = 0.0
    statuses = {sx.DONE: 0, sx.STOP: 0, sx.BAIL: 0}
    i, next_feed = 0, 0
    while i < steps:
        if i >= next_feed:  # a feature window every 40 steps (held in between)
            feed(fast, i)
            feed(ref, i)
            next_feed += 40
        n = int(rng.integers(1, 41))
        watch[:] = 0.0
        watch[sx.W_USE_FIELD] = rng.random() < 0.7
        watch[sx.W_TARGET_RAD] = rng.choice([0.1, -0.1, 0.25])
        watch[sx.W_TASK] = rng.random() < 0.8
        watch[sx.W_WINDOW] = rng.random() < 0.8
        watch[sx.W_CENTRE_RAD] = q_prev_ref + rng.normal(0.0, 0.02)
        watch[sx.W_SCALE] = rng.choice([1.0, 114.59155902616465])
        watch[sx.W_LIMIT] = 0.01 * watch[sx.W_SCALE]
        watch[sx.W_INSIDE] = (
            abs(q_prev_ref - watch[sx.W_CENTRE_RAD]) * watch[sx.W_SCALE] <= watch[sx.W_LIMIT]
        )
        watch[sx.W_FIELD_WATCH] = rng.random() < 0.5
        watch[sx.W_FIELD_ON] = rng.random() < 0.5
        t = _random_times(rng, watch, i, n)
        rows_fast = np.full((n, N_COLS), -5.0)
        rows_ref = rows_fast.copy()
        t_fast, t_ref = np.full(n, -7.0), np.full(n, -7.0)
        k, status, sig = fast.run_stretch(
            n, q_prev_fast, watch, field, rows_fast, template, COLS, t, t_fast
        )
        k_r, status_r, sig_r = reference_stretch(
            ref, n, q_prev_ref, watch, field, rows_ref, template, n_sig, t, t_ref
        )
        assert (k, status) == (k_r, status_r), i
        assert sig == sig_r, i
        assert rows_fast.tobytes() == rows_ref.tobytes(), i
        assert t_fast.tobytes() == t_ref.tobytes(), i
        statuses[status] += 1
        if sig is not None:
            q_prev_fast, q_prev_ref = sig.q_f_rad, sig_r.q_f_rad
        i += max(k, 1)
    return statuses


def _random_times(rng: np.random.Generator, watch: np.ndarray, i: int, n: int) -> np.ndarray:
    """Step times [s] from step ``i`` on, now and then one out of order or not finite,
    and random time rules in ``watch`` that fire inside the stretch about as often as
    not (groups of one or two clauses, some clamped)."""
    t = (i + 1 + np.arange(n)) * 1e-3
    watch[sx.W_PAUSED_S] = rng.choice([0.0, 0.25])
    tt0 = t[0] - watch[sx.W_PAUSED_S]
    watch[sx.W_T_LAST] = tt0 - rng.choice([1e-3, 0.0, -1e-3], p=[0.8, 0.1, 0.1])
    if rng.random() < 0.1:
        t[rng.integers(n)] = rng.choice([math.nan, math.inf, -1.0])
    n_clauses = int(rng.integers(0, sx.MAX_CLAUSES + 1))
    watch[sx.W_N_CLAUSES] = n_clauses
    for k in range(n_clauses):
        o = sx.W_CLAUSES + sx.CLAUSE_SIZE * k
        ref = tt0 - rng.uniform(-0.01, 0.01)
        thr = rng.uniform(-0.005, 1.5 * n * 1e-3)
        watch[o : o + sx.CLAUSE_SIZE] = (ref, thr, rng.random() < 0.3, rng.random() < 0.5)
    if n_clauses:
        watch[sx.W_CLAUSES + sx.CLAUSE_SIZE * (n_clauses - 1) + 3] = 1.0  # the last group ends
    return t
