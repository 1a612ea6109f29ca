"""Time-evolution figure of one run (panels A-I of the paper's supplementary figures)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from server.intent import Trajectory


def plot_time_evolution(
    traj: Trajectory,
    path: Path,
    title: str = "",
    start_rad: float | None = None,
    target_rad: float | None = None,
) -> Path:
    """Write panels A-I of ``traj`` to ``path`` (PNG or PDF); degrees on the angle axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = traj.t_s
    fig, axes = plt.subplots(3, 3, figsize=(15, 10), sharex=True, constrained_layout=True)
    ax = dict(zip("ABCDEFGHI", axes.ravel(), strict=True))

    ax["A"].plot(t, traj.e_norm[:, 0], color="tab:blue", lw=0.8, label="ch4 (extensor) input")
    ax["A"].plot(t, traj.e_norm[:, 1], color="tab:red", lw=0.8, label="ch8 (flexor) input")
    ax["A"].plot(t, traj.activation[:, 0], color="tab:blue", ls="--", label="a ext")
    ax["A"].plot(t, traj.activation[:, 1], color="tab:red", ls="--", label="a flex")
    ax["A"].set_ylabel("normalised [-]")

    ax["B"].plot(t, np.degrees(traj.q_r_rad), "g:", label="q_r")
    ax["B"].plot(t, np.degrees(traj.q_f_rad), "g-", label="q_f")
    if start_rad is not None:
        ax["B"].axhline(np.degrees(start_rad), color="k", ls=":", lw=0.8, label="start")
    if target_rad is not None:
        ax["B"].axhline(np.degrees(target_rad), color="k", lw=0.8, label="target")
    ax["B"].set_ylabel("joint angle [deg]")

    for key, j, name in (("C", 0, "MTU 1 (extensor)"), ("D", 1, "MTU 2 (flexor)")):
        for arr, label in (
            (traj.f_ce_n, "F_CE"),
            (traj.f_pee_n, "F_PEE"),
            (traj.f_see_n, "F_SEE"),
            (traj.f_sde_n, "F_SDE"),
        ):
            ax[key].plot(t, arr[:, j], lw=0.9, label=label)
        ax[key].set_ylabel(f"{name} force [N]")

    for j, m in enumerate(("1", "2")):
        ax["E"].plot(t, traj.k_muscle_n_m[:, j], lw=0.9, label=f"K^M_{m}")
        ax["E"].plot(t, traj.k_tendon_n_m[:, j], lw=0.9, ls="--", label=f"K^T_{m}")
        ax["F"].plot(t, traj.d_muscle_n_s_m[:, j], lw=0.9, label=f"D^M_{m}")
        ax["F"].plot(t, traj.d_tendon_n_s_m[:, j], lw=0.9, ls="--", label=f"D^T_{m}")
    ax["E"].set_ylabel("stiffness [N/m]")
    ax["E"].set_yscale("symlog", linthresh=1e3)
    ax["F"].set_ylabel("damping [N s/m]")
    ax["F"].set_yscale("symlog", linthresh=10.0)

    ax["G"].plot(t, traj.k_nm_rad, "k-", label="K")
    ax["G"].plot(t, traj.k_mtu_nm_rad, "r-", lw=0.8, label="sum K_i r_i^2 (contraction dynamics)")
    ax["G"].plot(t, traj.k_force_nm_rad, "b-", lw=0.8, label="sum F_i dr_i/dq (moment arms)")
    ax["G"].set_ylabel("joint stiffness [N m/rad]")

    ax["H"].plot(t, traj.d_nm_s_rad, "k-", label="D")
    ax["H"].set_ylabel("joint damping [N m s/rad]")

    ax["I"].plot(t, traj.tau_f_nm, "k-", label="tau_f")
    ax["I"].plot(t, traj.tau_ext_nm, "m-", label="tau_ext")
    active = np.abs(traj.tau_ext_nm) > 1e-9
    if active.any():
        ax["I"].fill_between(
            t, 0, 1, where=active, color="0.85", transform=ax["I"].get_xaxis_transform()
        )
    ax["I"].set_ylabel("torque [N m]")

    for key, a in ax.items():
        a.set_title(key, loc="left", fontweight="bold")
        a.grid(True, lw=0.3)
        a.legend(fontsize=7, loc="best")
    for a in axes[-1]:
        a.set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
