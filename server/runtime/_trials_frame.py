"""The live frame of a block of reaching trials: what the pages draw (cursor, target,
dwell, instructions) and the controller's state that only staff see (the payload's
markings in ``payloads.StateFrame`` decide who gets which field)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from server.task import Phase

if TYPE_CHECKING:
    from server.runtime._act_trials import Trials

__all__ = ["trials_frame"]


def trials_frame(trials: Trials, t_s: float) -> dict[str, Any]:
    """The block's fields of the live frame at ``t_s`` (session time, s): the
    controller's signals (angles in degrees), the target, the dwell and what the
    participant's page waits for. ``dwell_progress`` stands still while paused."""
    sig, st = trials.sig, trials.task.state
    a = sig.activations
    return {
        "q_r_deg": math.degrees(sig.q_r_rad),
        "q_f_deg": math.degrees(sig.q_f_rad),
        "k_nm_rad": float(sig.k_nm_rad),
        "d_nm_s_rad": float(sig.d_nm_s_rad),
        "tau_f_nm": float(sig.tau_f_nm),
        "tau_ext_nm": float(trials.tau_ext_nm),
        "activations": [float(v) for v in a],
        "target_deg": math.degrees(st.target_rad) if st.target_visible else None,
        "trial_index": st.trial if st.active else None,
        "block_index": trials.step.block_index,
        "trials_in_block": trials.step.block_trials,
        "n_trials": trials.step.block_trials,
        "target_visible": st.target_visible,
        "dwell_progress": min(
            1.0,
            st.dwell_s(trials.task_clock.task_t(trials.task_clock.t0_s if trials.paused else t_s))
            / trials.config.dwell_s,
        ),
        "in_target": st.phase is Phase.IN_TARGET,
        "task_phase": str(st.phase),
        "instruction": trials.instructions if trials.waiting else None,
        "waiting_for_participant": trials.waiting,
        "awaiting_task_shown": trials.awaiting_task_shown,
    }
