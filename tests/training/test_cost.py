"""The M cost: RMSE from the compiled kernel, penalties, rejection, threads."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from server.intent import MConfig, build_m_model
from server.kernels import simulate_batch
from server.kernels._layout import C_NONFINITE, N_COST
from server.protocol import MtuBounds, load_bounds
from server.training import (
    REJECT_COST_RAD,
    MObjective,
    Penalties,
    best_width_excess,
    load_dataset,
    m_rows,
    parameter_space,
)

BOUNDS = Path(__file__).resolve().parents[2] / "protocols" / "mtu_bounds.toml"


@pytest.fixture(scope="module")
def setup(tiny_dataset: Path):
    ds = load_dataset(tiny_dataset)
    config = MConfig()
    model = build_m_model(config)
    space = parameter_space(load_bounds(BOUNDS), config)
    return ds, model, space, m_rows(ds, "train")


def _independent(model, space, rows, x, lim=0.1):
    """Cost pieces from whole trajectories (simulate_batch), computed separately."""
    p = space.to_p(x)
    m = build_m_model(space.config(x, model.config))
    np.testing.assert_allclose(m.p, p, rtol=1e-15)
    sse_f = sse_r = 0.0
    n = kv = steps = 0
    strain = 0.0
    for i in range(len(rows.trial_start) - 1):
        sl = slice(rows.trial_start[i], rows.trial_start[i + 1])
        e, q = rows.e[sl], rows.q_rad[sl]
        tr = simulate_batch(m, e, 40, q0_rad=float(q[0]))
        at = np.arange(1, e.shape[0] + 1) * 40 - 1
        sse_f += float(np.sum((tr.q_f_rad[at] - q) ** 2))
        sse_r += float(np.sum((tr.q_r_rad[at] - q) ** 2))
        n += e.shape[0]
        kv += tr.k_violations
        steps += len(tr)
        l_see0 = p[:, 13]
        strain = max(strain, float(np.max((tr.l_mtu_m - tr.l_ce_m - l_see0) / l_see0)))
    return np.sqrt(sse_f / n), np.sqrt(sse_r / n), kv / steps, strain


def test_cost_equals_rmse_plus_penalties(setup) -> None:
    _, model, space, rows = setup
    rng = np.random.default_rng(1)
    with MObjective(model, rows, space, threads=1) as obj:
        for x in [space.from_p(model.p), *rng.uniform(size=(3, space.n))]:
            parts = obj.parts(x)
            rf, rr, kf, strain = _independent(model, space, rows, x)
            assert parts.rejected is None
            assert parts.rmse_qf_rad == pytest.approx(rf, rel=1e-9)
            assert parts.rmse_qr_rad == pytest.approx(rr, rel=1e-9)
            assert parts.k_violation_fraction == pytest.approx(kf, rel=1e-12)
            assert parts.max_tendon_strain == pytest.approx(strain, rel=1e-9)
            expected = rf + kf + parts.d_violation_fraction + max(0.0, strain - 0.1) / 0.1
            assert parts.cost == pytest.approx(min(expected, REJECT_COST_RAD), rel=1e-9)


def test_zero_weights_leave_the_rmse_and_q_r_uses_q_r(setup) -> None:
    _, model, space, rows = setup
    x = np.random.default_rng(2).uniform(size=space.n)
    zero = Penalties(0.0, 0.0, 0.0, 0.0)
    with MObjective(model, rows, space, penalties=zero, threads=1) as f:
        p = f.parts(x)
        assert p.cost == p.rmse_qf_rad
    with MObjective(model, rows, space, penalties=zero, signal="q_r", threads=1) as r:
        p = r.parts(x)
        assert p.cost == p.rmse_qr_rad
    with pytest.raises(ValueError, match="signal"):
        MObjective(model, rows, space, signal="q")  # type: ignore[arg-type]


def test_threads_do_not_change_the_result(setup) -> None:
    _, model, space, rows = setup
    x = np.random.default_rng(3).uniform(size=space.n)
    with (
        MObjective(model, rows, space, threads=1) as a,
        MObjective(model, rows, space, threads=2) as b,
    ):
        assert a.parts(x) == b.parts(x)


def test_non_finite_state_is_rejected(setup, monkeypatch) -> None:
    _, model, space, rows = setup
    with MObjective(model, rows, space, threads=1) as obj:
        bad = np.zeros(N_COST)
        bad[C_NONFINITE] = 1.0
        monkeypatch.setattr(obj, "raw", lambda p: bad)
        parts = obj.parts(space.from_p(model.p))
    assert parts.cost == REJECT_COST_RAD and parts.rejected == "non-finite state"


def test_width_constraint_is_infeasible_for_table_1(setup) -> None:
    _, model, space, rows = setup
    # table1.md read in metres: W_des + W_asc >= 0.05 m x (0.7 + 0.7) = 0.070 m, while
    # l_ce_init < l_MTU0 - l_see0 = 0.21 m / 3 = 0.070 m: no point satisfies it.
    assert best_width_excess(space, model, space.from_p(model.p)) > 0.0
    with MObjective(model, rows, space, threads=1) as obj:
        assert obj.apply_width is False


def test_width_penalty_applies_when_feasible(setup) -> None:
    _, model, _, rows = setup
    b = load_bounds(BOUNDS).model_dump()
    for name in ("dW_des", "dW_asc"):
        b["parameters"][name]["lower"] = 0.1
    space = parameter_space(MtuBounds.model_validate(b), model.config)
    x = space.from_p(model.p)  # the default's widths (3.4 + 0.714) l_ce_opt: violated
    with MObjective(model, rows, space, threads=1) as obj:
        assert obj.apply_width is True
        p = obj.parts(x)
    assert min(p.width_excess) > 0
    base = p.rmse_qf_rad + p.k_violation_fraction + p.d_violation_fraction
    base += max(0.0, p.max_tendon_strain - 0.1) / 0.1
    assert p.cost == pytest.approx(min(base + sum(p.width_excess), REJECT_COST_RAD), rel=1e-12)


def test_rows_must_hold_the_two_mtu_inputs(setup, tiny_dataset) -> None:
    _, model, space, _ = setup
    all_channels = load_dataset(tiny_dataset).rows("train")  # 8 columns: a silent misuse
    with pytest.raises(ValueError, match="2 MTU inputs"):
        MObjective(model, all_channels, space)
