"""Implicit pieces of the MTU model: backward-Euler step of l_CE and isometric equilibrium.

Scalar ``register_jitable`` functions (see ``_elements``).

Why backward Euler: the l_CE ODE is stiff (|dv/dl_CE| ~1e3–2e3 1/s along
low-activation trajectories of the 2014 set, ~4e4 1/s far from equilibrium, ~4e5 1/s
with D_se = 0.001), so explicit schemes need steps of microseconds; backward Euler is
L-stable at any step. A step solves ``g(l) = l - l_n - dt v(l) = 0`` (inputs at the new time) by
Newton's method with the analytical ``g' = 1 - dt dv/dl``.

Cost matters (the batch kernel calls this twice per 1 ms framework step), so:

- the start point extrapolates the velocity, ``l_n + dt (2 v_n - v_{n-1})``; it
  absorbs the smooth drift of the inputs (l_MTU, its rate, activation) and halves
  the evaluations of the plain ``l_n + dt v_n`` at low activation;
- Newton stops when the update computed at the current iterate, |dl|, is below
  ``BE_TOL_M``; the update is applied and the state at the new point is obtained by
  a first-order correction of the element values already evaluated (F + dF/dl dl)
  instead of a new evaluation. The remaining Newton error is ~M dl^2 with
  M = |g''/(2 g')| <~ 1/(2 x), x the smallest nonlinearity length (tendon strain
  near slack, ~1e-4 m), i.e. < 2e-13 m; forces are then exact to ~1e-9 N, while
  K_m and D_m keep the slopes of the evaluated point (relative error ~dl/x < 1e-5);
- typical 1 ms steps need 1–2 velocity evaluations, stiff transients a few more
  (worst seen: 18, with D_se = 0.001 and an activation jump; docs/mtu.md).
"""

from __future__ import annotations

from numba.extending import register_jitable

from ._elements import (
    C_FM,
    C_L_SEE0,
    C_LOPT,
    derive,
    f_isom,
    f_pee,
    f_see,
    hill_concentric,
    hill_eccentric,
)
from ._velocity import solve, state_from_parts

BE_TOL_M = 2e-9
# The training's cost evaluations accept a Newton update below this size instead
# (``be_step_tol``). Sized by the remainder ~M dl^2 with M = |g''/(2 g')| <~ 1/(2 x)
# ~ 5e3 1/m (above): sqrt(2e-9 / 5e3) = 6.3e-7 m. Measured on the 8 ms training split
# (5 parameter points, 36 k MTU-steps each, against the same step at BE_TOL_M): l_CE
# differs by 1e-11 m on average and at most 6e-8 m (where the bound on M does not
# hold). Most first updates from the extrapolated start are 1e-7-1e-6 m at 8 ms, so
# about half the steps end after one velocity evaluation instead of two
# (benchmarks/RESULTS.md "Newton tolerance of M's training"). Not exact: the training's
# answer changes within its seed-to-seed spread. The live loop, the readable framework
# and every stored evaluation keep BE_TOL_M.
BE_TOL_TRAIN_M = 6.3e-7
# Generous: near the branch kink with little damping Newton creeps from one side.
BE_MAX_ITER = 50
# Lower bound of g' = 1 - dt dv/dl: keeps Newton's direction should dv/dl > 0
# (possible on the descending limb) instead of dividing by ~0.
BE_MIN_SLOPE = 0.5
# Largest Newton update as a fraction of l_ce_opt: guards against wild first steps.
BE_MAX_STEP_REL = 0.05
# The paper's bounds on l_CE (table1.md): (0.001 l_ce_opt, 0.95 (l_MTU - l_see0)).
CLAMP_LOW_REL = 0.001
CLAMP_HIGH_REL = 0.95
# Status bits returned by be_step.
STATUS_NOT_CONVERGED = 1
STATUS_CLAMPED = 2


@register_jitable
def be_step_c(l_ce, v_ce, v_ce_prev, l_mtu_next, dl_mtu_next, a_next, dt, c, clamp):
    """:func:`be_step` taking the derived constants ``c = derive(p)``."""
    return be_step_tol(l_ce, v_ce, v_ce_prev, l_mtu_next, dl_mtu_next, a_next, dt, c, clamp,
                       BE_TOL_M)  # fmt: skip


@register_jitable
def be_step_tol(l_ce, v_ce, v_ce_prev, l_mtu_next, dl_mtu_next, a_next, dt, c, clamp, tol_m):
    """:func:`be_step_c` stopping Newton when the update is below ``tol_m`` [m]
    (``BE_TOL_M``: ``be_step_c`` itself; ``BE_TOL_TRAIN_M``: the training's cost)."""
    l_opt = c[C_LOPT]
    max_step = BE_MAX_STEP_REL * l_opt
    u = dl_mtu_next
    lo = CLAMP_LOW_REL * l_opt
    hi = CLAMP_HIGH_REL * (l_mtu_next - c[C_L_SEE0])
    if hi < lo:  # the lower bound wins if the interval is empty
        hi = lo
    l = l_ce + dt * (2.0 * v_ce - v_ce_prev)
    if clamp:
        l = min(max(l, lo), hi)
    n = 0
    status = STATUS_NOT_CONVERGED
    dl = 0.0
    while True:
        v, j, fb, fi, dfi, fp, kp, fs, ks, aa, da, bb, db = solve(l, l_mtu_next, u, a_next, c)
        n += 1
        gp = 1.0 - dt * j
        if gp < BE_MIN_SLOPE:
            gp = BE_MIN_SLOPE
        step = (l_ce + dt * v - l) / gp
        # g is increasing: at a bound with the root beyond it, the bound is the solution
        if clamp and ((l >= hi and step > 0.0) or (l <= lo and step < 0.0)):
            v = (l - l_ce) / dt
            aa, da, bb, db = hill_concentric(l, fi, dfi, a_next, c)
            if v > 0.0 and a_next * fi > 0.0:
                aa, da, bb, db = hill_eccentric(fi, dfi, a_next, aa, da, bb, c)
            s = state_from_parts(v, u, a_next, fi, dfi, fp, kp, fs, ks, aa, da, bb, db, c)
            return (l, v) + s + (0, n, STATUS_CLAMPED)  # noqa: RUF005 (numba tuples)
        if abs(step) < tol_m:
            status = 0
            dl = step
            break
        if n >= BE_MAX_ITER:
            break  # accept the evaluated point as it is, flagged
        if step > max_step:
            step = max_step
        elif step < -max_step:
            step = -max_step
        l += step
        if clamp:
            l = min(max(l, lo), hi)
    if fb == 0:
        v += j * dl
    s = state_from_parts(
        v, u, a_next, fi + dfi * dl, dfi, fp + kp * dl, kp, fs - ks * dl, ks,
        aa + da * dl, da, bb + db * dl, db, c,
    )  # fmt: skip
    l += dl
    if clamp:  # a last update < BE_TOL_M may cross a bound
        l = min(max(l, lo), hi)
    return (l, v) + s + (fb, n, status)  # noqa: RUF005 (numba tuples)


@register_jitable
def be_step(l_ce, v_ce, v_ce_prev, l_mtu_next, dl_mtu_next, a_next, dt, p, clamp):
    """One backward-Euler step of l_CE, returning the full state at the new time.

    Args: ``l_ce`` [m] and ``v_ce`` [m/s] at the current step and ``v_ce_prev`` [m/s]
    at the step before (the last two only shape Newton's start point; pass
    v_ce_prev = v_ce at the first step); l_MTU [m], dl_MTU/dt [m/s] and activation
    at the new time; dt [s]; parameter vector p; clamp (bool): hold l_CE inside the
    paper's bounds (0.001 l_ce_opt, 0.95 (l_MTU - l_see0)), the lower bound winning if
    they cross.

    Returns a 16-tuple, ``(l_ce,) + mtu_state + (n_newton, status)`` (indices
    ``B_*`` in ``_equations``): ``(l_ce, v, f_ce, f_pee, f_see, f_sde, f_isom, k_m, k_t,
    k_mtu, d_m, d_t, d_mtu, n_fallback, n_newton, status)``. v equals
    (l_ce - l_ce_prev)/dt (backward Euler) up to the Newton tolerance; when clamped it
    is exactly that realised rate, the forces are evaluated at it and the force
    balance does not hold (the bound acts as a stop). With clamp the iterates stay in
    the bounds, and a bound is accepted as soon as the root lies beyond it (g is
    increasing), so a held CE costs one evaluation per step. n_fallback = 1 if the
    accepted state used the discriminant fallback; n_newton = velocity evaluations;
    status bits ``STATUS_NOT_CONVERGED`` (after BE_MAX_ITER evaluations; the last
    evaluated point is kept) and ``STATUS_CLAMPED``.
    """
    c = derive(p)
    return be_step_c(l_ce, v_ce, v_ce_prev, l_mtu_next, dl_mtu_next, a_next, dt, c, clamp)


@register_jitable
def isometric_residual(l_ce, l_mtu, a, c):
    """h(l) = F_SEE - a F_max F_isom - F_PEE at v = 0 [N] and dh/dl_CE [N/m]."""
    fi, dfi = f_isom(l_ce, c)
    fp, kp = f_pee(l_ce, c)
    fs, ks = f_see(l_mtu - l_ce, c)
    fm = c[C_FM]
    return fs - a * fm * fi - fp, -ks - a * fm * dfi - kp


@register_jitable
def equilibrium_l_ce(l_mtu, a, p):
    """Isometric equilibrium l_CE [m] on (0, l_MTU): ``F_SEE = a F_max F_isom + F_PEE``.

    Safeguarded Newton (bisection whenever Newton leaves the bracket or converges
    slowly), to 1e-15 l_MTU. Returns ``(l_ce, ok)``; ok = 0 when the bracket holds no
    sign change (a slack tendon, l_MTU <= l_see0): no isometric equilibrium exists.
    """
    c = derive(p)
    lo = 0.0
    hi = l_mtu
    h_lo, _ = isometric_residual(lo, l_mtu, a, c)
    h_hi, _ = isometric_residual(hi, l_mtu, a, c)
    if not (h_lo > 0.0 and h_hi < 0.0):
        return 0.5 * l_mtu, 0
    l = l_mtu - c[C_L_SEE0]  # tendon just slack: h < 0 there, and the root is close
    if l <= lo or l >= hi:
        l = 0.5 * (lo + hi)
    tol = 1e-15 * l_mtu
    for _ in range(200):
        h, dh = isometric_residual(l, l_mtu, a, c)
        if h == 0.0:
            return l, 1
        if h > 0.0:
            lo = l
        else:
            hi = l
        if hi - lo <= tol:
            break
        ln = l - h / dh if dh != 0.0 else 0.5 * (lo + hi)
        if ln <= lo or ln >= hi or abs(ln - l) > 0.5 * (hi - lo):
            ln = 0.5 * (lo + hi)
        if abs(ln - l) <= tol:
            return ln, 1
        l = ln
    return l, 1
