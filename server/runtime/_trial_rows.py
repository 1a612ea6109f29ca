"""One ``state`` row per 1 ms step of a reaching block (storage's STATE_COLUMNS)."""

from __future__ import annotations

from typing import Any

import numpy as np

from server.intent.stretch import SIGNAL_COLUMNS
from server.runtime._streams import PHASE_CODES
from server.task import Phase


class HeldSignals:
    """Signals held when no controller step has run yet (all zero at the start angle)."""

    __slots__ = (
        "activations",
        "d_nm_s_rad",
        "dq_f_rad_s",
        "dq_r_rad_s",
        "k_nm_rad",
        "q_f_rad",
        "q_r_rad",
        "tau_f_nm",
        "tau_r_nm",
    )

    def __init__(self, q0_rad: float) -> None:
        self.q_r_rad = self.q_f_rad = q0_rad
        self.dq_r_rad_s = self.dq_f_rad_s = 0.0
        self.tau_r_nm = self.tau_f_nm = self.k_nm_rad = self.d_nm_s_rad = 0.0
        self.activations = np.zeros(0)


def fill_state_row(
    r: np.ndarray,
    idx: dict[str, int],
    sig: Any,
    st: Any,
    tau_ext_nm: float,
    u: tuple[float, float],
    width_rad: float,
    block_index: int,
    compute_s: float,
) -> None:
    """Fill row ``r`` (NaN-initialised, columns by ``idx``) from the step's signals
    ``sig``, the reaching state ``st``, the excitations ``u`` (flexor, extensor)."""
    r[idx["q_r_rad"]] = sig.q_r_rad
    r[idx["dq_r_rad_s"]] = sig.dq_r_rad_s
    r[idx["q_f_rad"]] = sig.q_f_rad
    r[idx["dq_f_rad_s"]] = sig.dq_f_rad_s
    r[idx["tau_r_nm"]] = sig.tau_r_nm
    r[idx["tau_f_nm"]] = sig.tau_f_nm
    r[idx["tau_ext_nm"]] = tau_ext_nm
    r[idx["k_nm_rad"]] = sig.k_nm_rad
    r[idx["d_nm_s_rad"]] = sig.d_nm_s_rad
    a = sig.activations
    if len(a) == 2:  # (extensor, flexor), the channel order of the protocol (4, 8)
        r[idx["a_ext"]] = a[0]
        r[idx["a_flex"]] = a[1]
    r[idx["u_flex"]] = u[0]
    r[idx["u_ext"]] = u[1]
    if st.target_visible:
        r[idx["target_rad"]] = st.target_rad
        r[idx["target_width_rad"]] = width_rad
        r[idx["in_target"]] = 1.0 if st.phase is Phase.IN_TARGET else 0.0
    else:
        r[idx["in_target"]] = 0.0
    r[idx["block_index"]] = block_index
    r[idx["trial_index"]] = st.trial if st.active else -1
    r[idx["phase"]] = PHASE_CODES.get(str(st.phase), -1)
    r[idx["tick_compute_s"]] = compute_s


def state_row_template(
    n_cols: int,
    idx: dict[str, int],
    sig: Any,
    st: Any,
    tau_ext_nm: float,
    u: tuple[float, float],
    width_rad: float,
    block_index: int,
    compute_s: float,
) -> np.ndarray:
    """A row (n_cols,) as ``fill_state_row`` fills a fresh one: the block writer's
    template (a stretch writes its steps' signals over it, ``server.intent.stretch``)."""
    r = np.full(n_cols, np.nan)
    fill_state_row(r, idx, sig, st, tau_ext_nm, u, width_rad, block_index, compute_s)
    return r


def signal_columns(idx: dict[str, int]) -> np.ndarray:
    """The row columns (N_SIG,) int64 of the step signals, in ``server.intent.stretch``'s
    S_* order."""
    return np.array([idx[name] for name in SIGNAL_COLUMNS], dtype=np.int64)
