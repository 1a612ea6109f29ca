"""The virtual participant's body: neural controller + muscles + wrist, stepped at dt.

One step (time t -> t + dt), inputs: the intended state at t + lead (``q_ff``,
``dq_ff``, ``ddq_ff``; the lead anticipates activation dynamics), the intended
angle and velocity at t (``q_ref``, ``dq_ref``; kept for the delayed feedback),
the co-contraction level c in drive units, and the intended ulnar-radial angle.

Neural controller (the participant's internal model ``model_*``):

    tau_ff = I_m ddq_ff - tau_pass_m(q_ff, dq_ff)          (inverse dynamics)
    tau_fb = (k_fb + k_fb_cc c)(q_ref(t-d) - q_felt) + b_fb (dq_ref(t-d) - dq_felt)
    q_felt = q(t - d) + proprioceptive noise,   d = feedback delay
    tau = tau_ff + tau_fb;  tau_cc = (c + k_urd |q_urd_ref|) min(T_flex, T_ext)
    tau_flex = sqrt(tau_cc^2 + tau^2/4) + tau/2,  tau_ext = tau_flex - tau  (both >= 0)
    u_i = tau_i / T_i,  T_i = r_i F_max,i f_L(lambda_i(q_ff)) f_V(v~_i(dq_ff))   (model)

then coupling u_i <- (1 - k) u_i + k u_j, signal-dependent motor noise
u_i <- u_i (1 + s n1_i) + s0 n2_i (n: unit-variance Ornstein-Uhlenbeck noise,
time constant ``noise_tau_s``) and clipping to [0, max_drive]. The drives are
what the EMG shows (extensor = column 0, flexor = column 1).

Wrist (the truth): activation dynamics, muscle forces (``_muscle``) and

    I ddq = r_f F_f - r_e F_e - k (q - q0) - b dq + tau_limit(q)

by semi-implicit Euler; deviation: second-order tracker of the intended angle.
The muscles and their short-range stiffness are in ``_muscle``; the compiled
step in ``_kernel``. Random numbers are drawn in fixed blocks of steps, so the
output never depends on how the caller groups its steps (``step`` one at a time
or ``run`` over arrays give identical numbers).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._individual import Individual
from ._kernel import (
    N_S,
    S_A_EXT,
    S_A_FLEX,
    S_DQ,
    S_DQ_URD,
    S_NOISE,
    S_Q,
    S_Q_URD,
    S_U_EXT,
    S_U_FLEX,
    body_params,
    run_jit,
    step_jit,
)

NOISE_BLOCK = 2048  # steps per block of random numbers


@dataclass(frozen=True, slots=True)
class BodyState:
    """Snapshot of the body: FE angle [rad] and velocity [rad/s], activations and drives
    [0, 1], URD angle [rad] and velocity [rad/s]."""

    q_rad: float
    dq_rad_s: float
    a_ext: float
    a_flex: float
    u_ext: float
    u_flex: float
    q_urd_rad: float
    dq_urd_rad_s: float


class VirtualBody:
    """The stateful simulator of one participant's body (see the module docstring)."""

    def __init__(
        self,
        ind: Individual,
        motor_rng: np.random.Generator,
        proprio_rng: np.random.Generator,
        *,
        dt_s: float = 0.001,
        q0_rad: float = 0.0,
    ) -> None:
        if not dt_s > 0:
            raise ValueError(f"dt_s: must be > 0, got {dt_s}")
        self.ind = ind
        self.dt_s = float(dt_s)
        self._P = body_params(ind, dt_s)
        self._motor_rng = motor_rng
        self._proprio_rng = proprio_rng
        nd = max(1, round(ind.feedback_delay_s / dt_s))
        self._ring = np.tile(np.array([q0_rad, 0.0, q0_rad, 0.0]), (nd, 1))
        self._S = np.zeros(N_S)
        self._S[S_Q] = q0_rad
        self._S[S_NOISE : S_NOISE + 4] = motor_rng.standard_normal(4)  # stationary OU start
        self._k = 0
        self._Z = np.zeros((0, 5))
        self._n_block = 0
        self._zi = 0

    # --- state ---------------------------------------------------------------------------
    @property
    def q(self) -> float:
        """Flexion-extension angle [rad] (+ = flexion)."""
        return float(self._S[S_Q])

    @property
    def q_urd(self) -> float:
        """Ulnar-radial deviation angle [rad] (+ = ulnar)."""
        return float(self._S[S_Q_URD])

    @property
    def drives(self) -> tuple[float, float]:
        """Drives (extensor, flexor) of the last step."""
        return float(self._S[S_U_EXT]), float(self._S[S_U_FLEX])

    @property
    def state(self) -> BodyState:
        s = self._S
        return BodyState(
            *(
                float(s[i])
                for i in (S_Q, S_DQ, S_A_EXT, S_A_FLEX, S_U_EXT, S_U_FLEX, S_Q_URD, S_DQ_URD)
            )
        )

    @property
    def steps(self) -> int:
        """Steps taken since creation."""
        return self._k

    # --- noise -----------------------------------------------------------------------------
    def _new_block(self) -> None:
        m = self._motor_rng.standard_normal((NOISE_BLOCK, 4))
        p = self._proprio_rng.standard_normal((NOISE_BLOCK, 1))
        self._Z = np.concatenate([m, p], axis=1)
        self._n_block = NOISE_BLOCK
        self._zi = 0

    # --- for a caller that runs body_step in its own compiled loop (``_reach_kernel``) --
    def place_state(self, S: np.ndarray, P: np.ndarray, ring: np.ndarray) -> None:
        """Keep the state S (N_S,), parameters P (N_P,) and delay line ``ring`` (nd, 4) in
        the caller's arrays from now on (views of a packed array, see
        ``_fused_read.pack_read_state``); their values are copied in."""
        S[:], P[:], ring[:] = self._S, self._P, self._ring
        self._S, self._P, self._ring = S, P, ring

    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(S (N_S,), delay line (nd, 4), P (N_P,), noise block (rows, 5)): the arrays that
        ``_kernel.body_step`` works on; S and the delay line are updated in place."""
        return self._S, self._ring, self._P, self._Z

    @property
    def noise_row(self) -> int:
        """The noise block's row the next step uses (== rows: a new block is due)."""
        return self._zi

    def refill_noise(self) -> None:
        """Draw the next noise block, as ``step`` does when the block is used up."""
        self._new_block()

    def stepped(self, steps: int, noise_row: int) -> None:
        """Account for ``steps`` steps taken by a compiled caller, now at ``noise_row``."""
        self._k += steps
        self._zi = noise_row

    def _noise_rows(self, n: int) -> np.ndarray:
        parts = []
        while n > 0:
            if self._zi >= self._Z.shape[0]:
                self._new_block()
            take = min(n, self._Z.shape[0] - self._zi)
            parts.append(self._Z[self._zi : self._zi + take])
            self._zi += take
            n -= take
        return np.concatenate(parts) if parts else np.zeros((0, 5))

    # --- stepping --------------------------------------------------------------------------
    def step(
        self,
        q_ff: float,
        dq_ff: float,
        ddq_ff: float,
        q_ref: float,
        dq_ref: float,
        cocontraction: float,
        q_urd_ref: float = 0.0,
    ) -> tuple[float, float]:
        """Advance one step; returns the drives (extensor, flexor) applied in it.

        ``q_ff, dq_ff, ddq_ff``: intended FE state at t + feedforward lead [rad, rad/s,
        rad/s²]; ``q_ref, dq_ref``: intended FE state at t; ``cocontraction`` [0, 1]
        drive units; ``q_urd_ref``: intended deviation [rad].
        """
        if self._zi >= self._n_block:
            self._new_block()
        S = self._S
        step_jit(S, self._ring, self._k, self._P, float(q_ff), float(dq_ff), float(ddq_ff),
                 float(q_ref), float(dq_ref), float(cocontraction), float(q_urd_ref),
                 self._Z, self._zi)  # fmt: skip
        self._zi += 1
        self._k += 1
        return S.item(S_U_EXT), S.item(S_U_FLEX)

    def run(
        self,
        q_ff: np.ndarray,
        dq_ff: np.ndarray,
        ddq_ff: np.ndarray,
        q_ref: np.ndarray,
        dq_ref: np.ndarray,
        cocontraction: np.ndarray,
        q_urd_ref: np.ndarray,
    ) -> np.ndarray:
        """``step`` over arrays (n,) (same meaning); returns (n, 4): FE and URD angle at
        each tick before its step, and the drives (extensor, flexor) applied in it."""
        args = [
            np.ascontiguousarray(a, dtype=np.float64)
            for a in (q_ff, dq_ff, ddq_ff, q_ref, dq_ref, cocontraction, q_urd_ref)
        ]
        n = args[3].shape[0]
        if any(a.shape != (n,) for a in args):
            raise ValueError("VirtualBody.run: all inputs must have the same shape (n,)")
        out = np.empty((n, 4))
        run_jit(self._S, self._ring, self._k, self._P, *args, self._noise_rows(n), out)
        self._k += n
        return out
