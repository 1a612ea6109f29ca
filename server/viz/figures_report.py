"""Figures of the analysis report (PNG bytes, ready to embed or to write to a file).

- :func:`plot_measure_boxes`: box plots per measure for M and B, free space and force
  field (the paper's main results figure), one point per participant;
- :func:`plot_questionnaire_shares`: answer shares of the choice items (Q1-Q3) per
  method and condition;
- :func:`plot_mi_vs_tr`: MI(tau_f; q_r) and the two CMIs against TR, one point per trial;
- :func:`plot_stored_trial`: time-evolution panels A-I of one stored trial from the
  columns of the ``state`` stream (the MTU internals of the paper's panels C-F are not
  stored; those panels show the stored velocities, torques, speed and power instead;
  ``plot_time_evolution`` of ``figures_time`` draws the full set for a simulation).

Pure plotting: data in, bytes out; the Agg backend, no display.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

METHOD_COLORS: dict[str, str] = {"M": "tab:green", "B": "tab:orange"}
GROUPS: tuple[tuple[str, str], ...] = (("M", "free"), ("B", "free"), ("M", "field"), ("B", "field"))
CONDITION_LABELS: dict[str, str] = {"free": "free space", "field": "force field"}
MAX_POINTS = 3000


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _subplots(nrows: int, ncols: int, *, dpi: int, **kw: Any) -> tuple[Any, Any]:
    """``plt.subplots`` at the dpi the figure is saved with: the layout pass and the
    drawing then use one renderer, whose cache of text extents measures each label once."""
    return _plt().subplots(nrows, ncols, dpi=dpi, **kw)


def _png(fig: Any, dpi: int) -> bytes:
    """Lay ``fig`` out (tight layout) and return it as PNG bytes at ``dpi``."""
    fig.tight_layout()
    # tight_layout() leaves a placeholder layout engine on the figure, and savefig draws a
    # figure that has any engine twice (a first draw without output, which only a
    # constrained layout needs). The layout is done: without an engine, one draw.
    fig.set_layout_engine(None)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    _plt().close(fig)
    return buf.getvalue()


def _finite(v: Sequence[float]) -> np.ndarray:
    a = np.asarray(list(v), dtype=np.float64)
    return a[np.isfinite(a)]


def plot_measure_boxes(
    values: Mapping[str, Mapping[tuple[str, str], Sequence[float]]],
    labels: Mapping[str, str],
    p_values: Mapping[tuple[str, str], float] | None = None,
    *,
    title: str = "",
    dpi: int = 90,
) -> bytes:
    """Box plots of ``values[measure][(method, condition)]`` (one value per participant).

    ``labels[measure]`` is the axis label (with its unit); ``p_values[(measure,
    condition)]`` (optional) is written above each M/B pair.
    """
    names = list(values)
    ncol = 4
    nrow = max(1, math.ceil(len(names) / ncol))
    fig, axes = _subplots(nrow, ncol, figsize=(4.0 * ncol, 3.2 * nrow), squeeze=False, dpi=dpi)
    rng = np.random.default_rng(0)  # jitter of the points only
    for ax, name in zip(axes.ravel(), names, strict=False):
        data = [_finite(values[name].get(g, ())) for g in GROUPS]
        pos = [1, 2, 4, 5]
        shown = [(p, d, g) for p, d, g in zip(pos, data, GROUPS, strict=True) if d.size]
        if shown:
            bp = ax.boxplot(
                [d for _, d, _ in shown],
                positions=[p for p, _, _ in shown],
                widths=0.6,
                patch_artist=True,
                showfliers=False,
            )
            for patch, (_, _, g) in zip(bp["boxes"], shown, strict=True):
                patch.set_facecolor(METHOD_COLORS[g[0]])
                patch.set_alpha(0.45)
            for p, d, g in shown:
                x = p + rng.uniform(-0.12, 0.12, d.size)
                ax.plot(x, d, "o", ms=3.5, color=METHOD_COLORS[g[0]], mec="k", mew=0.4)
        else:
            ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center")
        ax.set_xticks(pos, ["M", "B", "M", "B"])
        ax.set_xlim(0.2, 5.8)
        ax.set_ylabel(labels.get(name, name), fontsize=8)
        ax.grid(True, axis="y", lw=0.3)
        trans = ax.get_xaxis_transform()
        for cond, x in (("free", 1.5), ("field", 4.5)):
            ax.text(x, -0.16, CONDITION_LABELS[cond], transform=trans, ha="center", fontsize=8)
            p = (p_values or {}).get((name, cond))
            if p is not None and math.isfinite(p):
                ax.text(x, 1.01, f"p = {p:.3g}", transform=trans, ha="center", fontsize=7)
    for ax in axes.ravel()[len(names) :]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title)
    return _png(fig, dpi)


def plot_questionnaire_shares(
    counts: Mapping[str, Mapping[tuple[str, str], Mapping[str, int]]],
    options: Mapping[str, Sequence[tuple[str, str]]],
    *,
    dpi: int = 90,
) -> bytes:
    """Stacked bars of answer shares: ``counts[item][(method, condition)][option_id]``.

    ``options[item]`` gives the option ids and labels in display order.
    """
    plt = _plt()
    items = list(counts)
    fig, axes = _subplots(1, len(items), figsize=(4.5 * len(items), 3.2), squeeze=False, dpi=dpi)
    cmap = plt.get_cmap("RdYlGn_r")
    for ax, item in zip(axes.ravel(), items, strict=True):
        opts = list(options.get(item, ()))
        colors = [cmap(i / max(1, len(opts) - 1)) for i in range(len(opts))]
        ylabels = []
        for y, g in enumerate(GROUPS):
            c = counts[item].get(g, {})
            total = sum(c.values())
            ylabels.append(f"{g[0]} {CONDITION_LABELS[g[1]]} (n={total})")
            left = 0.0
            for (oid, _), col in zip(opts, colors, strict=True):
                share = 100.0 * c.get(oid, 0) / total if total else 0.0
                ax.barh(y, share, left=left, color=col, edgecolor="k", lw=0.3)
                left += share
        ax.set_yticks(range(len(GROUPS)), ylabels, fontsize=8)
        ax.invert_yaxis()
        ax.set_xlim(0, 100)
        ax.set_xlabel("share of answers [%]")
        ax.set_title(item, loc="left", fontweight="bold")
        handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in colors]
        ax.legend(handles, [lab for _, lab in opts], fontsize=6, loc="lower right")
    return _png(fig, dpi)


def plot_mi_vs_tr(points: Sequence[Mapping[str, Any]], *, dpi: int = 90) -> bytes:
    """MI(tau_f; q_r), CMI(q_r; q_f | K) and CMI(q_r; q_f | D) [nat] against TR [s].

    ``points``: one mapping per trial with keys method, condition, success, tr_s,
    mi_tauf_qr_nat, cmi_qr_qf_given_k_nat, cmi_qr_qf_given_d_nat.
    """
    rows = (
        ("mi_tauf_qr_nat", "MI(tau_f; q_r) [nat]"),
        ("cmi_qr_qf_given_k_nat", "CMI(q_r; q_f | K) [nat]"),
        ("cmi_qr_qf_given_d_nat", "CMI(q_r; q_f | D) [nat]"),
    )
    fig, axes = _subplots(3, 2, figsize=(10, 9), sharex=True, squeeze=False, dpi=dpi)
    for j, cond in enumerate(("free", "field")):
        for i, (key, label) in enumerate(rows):
            ax = axes[i, j]
            for meth in ("M", "B"):
                for ok, marker in ((True, "o"), (False, "x")):
                    sel = [
                        p
                        for p in points
                        if p["method"] == meth
                        and p["condition"] == cond
                        and bool(p["success"]) == ok
                    ]
                    if not sel:
                        continue
                    ax.plot(
                        [p["tr_s"] for p in sel],
                        [p[key] for p in sel],
                        marker,
                        ms=3.5,
                        alpha=0.7,
                        color=METHOD_COLORS[meth],
                        label=f"{meth} {'success' if ok else 'failure'}",
                    )
            ax.grid(True, lw=0.3)
            if j == 0:
                ax.set_ylabel(label)
            if i == 0:
                ax.set_title(CONDITION_LABELS[cond])
                if ax.get_legend_handles_labels()[0]:
                    ax.legend(fontsize=7, loc="upper right")
            if i == len(rows) - 1:
                ax.set_xlabel("TR [s]")
    return _png(fig, dpi)


def plot_stored_trial(
    t_s: np.ndarray,
    cols: Mapping[str, np.ndarray],
    *,
    start_rad: float,
    target_rad: float,
    tol_rad: float,
    title: str = "",
    dpi: int = 80,
) -> bytes:
    """Panels A-I of one trial from stored ``state`` columns (SI units; angles drawn in deg).

    A inputs and activations; B q_r, q_f, start, target and in-target band; C velocities;
    D intent torque tau_r; E speed |dq_f| (SPARC's input); F power tau_f dq_f (energy's
    integrand); G stiffness K; H damping D; I tau_f and tau_ext (field active shaded).
    Missing columns leave their panel with a note.
    """
    # Drawn at <= MAX_POINTS per line: the figure shows shapes, not single samples.
    step = max(1, math.ceil(len(t_s) / MAX_POINTS))
    t = np.asarray(t_s, dtype=np.float64)[::step] - float(t_s[0])
    cols = {k: np.asarray(v, dtype=np.float64)[::step] for k, v in cols.items()}
    fig, axes = _subplots(3, 3, figsize=(14, 9), sharex=True, dpi=dpi)
    ax = dict(zip("ABCDEFGHI", axes.ravel(), strict=True))

    def line(key: str, name: str, **kw: Any) -> None:
        if name in cols and np.isfinite(cols[name]).any():
            ax[key].plot(t, cols[name], lw=0.9, label=kw.pop("label", name), **kw)

    line("A", "u_ext", color="tab:blue", label="u ext (ch4)")
    line("A", "u_flex", color="tab:red", label="u flex (ch8)")
    line("A", "a_ext", color="tab:blue", ls="--", label="a ext")
    line("A", "a_flex", color="tab:red", ls="--", label="a flex")
    ax["A"].set_ylabel("normalised [-]")

    deg = np.degrees
    if "q_r_rad" in cols:
        ax["B"].plot(t, deg(cols["q_r_rad"]), "g:", label="q_r")
    if "q_f_rad" in cols:
        ax["B"].plot(t, deg(cols["q_f_rad"]), "g-", label="q_f")
    ax["B"].axhline(math.degrees(start_rad), color="k", ls=":", lw=0.8, label="start")
    ax["B"].axhspan(
        math.degrees(target_rad - tol_rad),
        math.degrees(target_rad + tol_rad),
        color="tab:purple",
        alpha=0.2,
        label="in target",
    )
    ax["B"].axhline(math.degrees(target_rad), color="tab:purple", lw=0.8, label="target")
    ax["B"].set_ylabel("joint angle [deg]")

    if "dq_r_rad_s" in cols:
        ax["C"].plot(t, deg(cols["dq_r_rad_s"]), "g:", lw=0.9, label="dq_r")
    if "dq_f_rad_s" in cols:
        ax["C"].plot(t, deg(cols["dq_f_rad_s"]), "g-", lw=0.9, label="dq_f")
        ax["E"].plot(t, deg(np.abs(cols["dq_f_rad_s"])), "k-", lw=0.9, label="|dq_f|")
    ax["C"].set_ylabel("velocity [deg/s]")
    ax["E"].set_ylabel("speed [deg/s]")
    line("D", "tau_r_nm", color="k", label="tau_r")
    ax["D"].set_ylabel("intent torque [N m]")
    if "tau_f_nm" in cols and "dq_f_rad_s" in cols:
        ax["F"].plot(t, cols["tau_f_nm"] * cols["dq_f_rad_s"], "k-", lw=0.9, label="tau_f dq_f")
    ax["F"].set_ylabel("power [W]")
    line("G", "k_nm_rad", color="k", label="K")
    ax["G"].set_ylabel("joint stiffness [N m/rad]")
    line("H", "d_nm_s_rad", color="k", label="D")
    ax["H"].set_ylabel("joint damping [N m s/rad]")
    line("I", "tau_f_nm", color="k", label="tau_f")
    line("I", "tau_ext_nm", color="m", label="tau_ext")
    if "tau_ext_nm" in cols:
        active = np.abs(cols["tau_ext_nm"]) > 1e-9
        if active.any():
            ax["I"].fill_between(
                t, 0, 1, where=active, color="0.85", transform=ax["I"].get_xaxis_transform()
            )
    ax["I"].set_ylabel("torque [N m]")
    for key, a in ax.items():
        a.set_title(key, loc="left", fontweight="bold")
        a.grid(True, lw=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=7, loc="upper right")
        else:
            a.text(0.5, 0.5, "not stored", transform=a.transAxes, ha="center", va="center")
    for a in axes[-1]:
        a.set_xlabel("time from target onset [s]")
    if title:
        fig.suptitle(title, fontsize=10)
    return _png(fig, dpi)
