"""Hand-built sessions for the analysis tests, written through the storage API.

Each trial runs the real reaching task (``server.task.ReachingTask``) over a known
cursor trajectory on the 1 ms grid, so onset, outcome and end time are the task's.
Trajectories (relative to target onset, target T):

- ``direct``: minimum-jerk 0 -> T in 1 s, then held;
- ``near_miss``: minimum-jerk to T + 3 deg (through the target and out), held 0.5 s,
  back to T in 0.5 s, held: one near miss, then success;
- ``timeout``: minimum-jerk to T - 5 deg (never in target), held until the timeout.

Stored per step: every column of the state stream (q_r = q_f lagged, dq by
differences, tau_f, tau_ext (field blocks only, while near the target), K, D ...).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from server.metrics import TrialData
from server.protocol import Protocol, load_protocol
from server.storage import Answer, SessionStore, Trial, state_schema
from server.task import ReachingTask, Success, TargetShown, Timeout, reaching_config

PROTOCOLS = Path(__file__).resolve().parents[2] / "protocols"
DT_S = 1e-3


def paper_protocol(timeout_s: float = 8.0, rest_s: float = 1.0) -> Protocol:
    """protocols/paper.toml with a shorter timeout and rest (fewer samples to write)."""
    p = load_protocol(PROTOCOLS / "paper.toml")
    task = p.task.model_copy(update={"timeout_s": timeout_s, "rest_s": rest_s})
    return Protocol.model_validate({**p.resolved(), "task": task.model_dump(mode="json")})


def _minjerk(t: np.ndarray, q0: float, q1: float, dur: float) -> np.ndarray:
    s = np.clip(t / dur, 0.0, 1.0)
    return q0 + (q1 - q0) * (10 * s**3 - 15 * s**4 + 6 * s**5)


def cursor(kind: str, t_rel: np.ndarray, target: float) -> np.ndarray:
    """Cursor angle [rad] at ``t_rel`` s after onset (0 before it)."""
    d3, d5 = math.radians(3.0), math.radians(5.0)
    t = np.maximum(t_rel, 0.0)
    if kind == "direct":
        q = _minjerk(t, 0.0, target, 1.0)
    elif kind == "near_miss":
        sign = 1.0 if target >= 0 else -1.0
        over = target + sign * d3
        q = np.where(t < 1.5, _minjerk(t, 0.0, over, 1.0), _minjerk(t - 1.5, over, target, 0.5))
    elif kind == "timeout":
        q = _minjerk(t, 0.0, target - math.copysign(d5, target), 1.0)
    else:
        raise ValueError(kind)
    return np.where(t_rel < 0, 0.0, q)


@dataclass(frozen=True)
class BuiltTrial:
    """What the test knows about a trial it built: the window and the task's outcome."""

    block_index: int
    trial_index: int
    method: str
    condition: str
    kind: str
    target_rad: float
    onset_t_s: float
    end_t_s: float
    outcome: str
    near_misses: int
    t_s: np.ndarray  # the window [onset, end]
    cols: dict[str, np.ndarray]  # the window's stored columns


def _columns(t: np.ndarray, q_f: np.ndarray, target: np.ndarray, field: bool) -> dict:
    n = t.shape[0]
    q_r = np.concatenate([q_f[:1].repeat(30), q_f])[:n] * 1.02 + 0.001  # lagged, scaled
    dq_f = np.gradient(q_f, DT_S)
    dq_r = np.gradient(q_r, DT_S)
    k = 20.0 + 15.0 * np.abs(np.sin(3.0 * t)) + 5.0 * np.abs(q_f)
    d = 0.5 + 0.3 * np.abs(np.cos(2.0 * t))
    tau_f = k * (q_r - q_f) + 2.0 * dq_r + 3.0 * np.sin(5.0 * t)
    near = np.isfinite(target) & (np.abs(q_f - np.nan_to_num(target)) < math.radians(10))
    tau_ext = np.where(near, -2.0 * np.sign(np.nan_to_num(target)), 0.0) if field else 0.0 * t
    zeros = np.zeros(n)
    cols = {
        "q_r_rad": q_r, "dq_r_rad_s": dq_r, "q_f_rad": q_f, "dq_f_rad_s": dq_f,
        "tau_r_nm": 0.5 * tau_f, "tau_f_nm": tau_f, "tau_ext_nm": tau_ext,
        "k_nm_rad": k, "d_nm_s_rad": d, "a_flex": zeros + 0.1, "a_ext": zeros + 0.1,
        "u_flex": zeros + 0.1, "u_ext": zeros + 0.1, "target_rad": target,
        "target_width_rad": np.where(np.isfinite(target), math.radians(1.2), np.nan),
        "in_target": zeros, "block_index": zeros, "trial_index": zeros, "phase": zeros,
        "tick_compute_s": zeros,
    }  # fmt: skip
    assert set(cols) == set(state_schema().names)
    return cols


class SessionBuilder:
    """Writes trials one after another on the session clock."""

    def __init__(self, folder: Path, session_id: str, participant: str, population: str):
        self.protocol = paper_protocol()
        self.config = reaching_config(self.protocol)
        self.store = SessionStore.create(
            folder, session_id, participant,
            streams=[state_schema()], meta={"participant": {"population": population}},
        )  # fmt: skip
        self.writer = self.store.writer()
        self.writer.set_protocol(self.protocol.resolved())
        self.t_s = 1.0
        self.built: list[BuiltTrial] = []

    def trial(
        self,
        block_index: int,
        trial_index: int,
        target_index: int,
        kind: str,
        *,
        tail_s: float = 0.5,
    ) -> BuiltTrial:
        block = self.protocol.blocks[block_index]
        target = self.config.targets_rad[target_index]
        task = ReachingTask(self.config)
        t0 = self.t_s
        task.start_trial(t0, trial_index, target_index)
        self.writer.start_trial(
            block_index, trial_index, t0, payload={"target_index": target_index}
        )
        onset = end = None
        outcome = ""
        nm = 0
        ts: list[float] = []
        qs: list[float] = []
        # The cursor after onset, evaluated once for the whole window (one numpy call per
        # sample made the builder the slowest part of the analysis tests); the same times
        # t0 + k * DT_S - onset as sample by sample.
        traj = np.empty(0)
        k_on = 0
        k = 0
        while end is None or ts[-1] < end + tail_s - 1e-9:
            t = t0 + k * DT_S
            k += 1
            if onset is None:
                q = 0.0
            else:
                i = k - 1 - k_on  # this sample's index from onset
                assert i < traj.shape[0], "trial longer than timeout + tail"
                q = float(traj[i])
            if end is None:
                for ev in task.step(t, q):
                    if isinstance(ev, TargetShown):
                        onset = t
                        k_on = k - 1
                        n = round((self.protocol.task.timeout_s + tail_s) / DT_S) + 10
                        traj = cursor(kind, (t0 + np.arange(k_on, k_on + n) * DT_S) - onset, target)
                        self.writer.append_event(
                            "target_shown", t, block_index=block_index, trial_index=trial_index
                        )
                    elif isinstance(ev, Success | Timeout):
                        end, outcome, nm = t, ev.kind, ev.near_misses
            ts.append(t)
            qs.append(q)
        t_arr, q_arr = np.array(ts), np.array(qs)
        visible = (t_arr >= onset) & (t_arr <= end)
        target_col = np.where(visible, target, np.nan)
        cols = _columns(t_arr, q_arr, target_col, block.kind == "force_field")
        for i in range(0, t_arr.shape[0], 4000):  # in batches, like the loop
            sl = slice(i, i + 4000)
            self.writer.append_samples("state", t_arr[sl], {c: v[sl] for c, v in cols.items()})
        self.writer.end_trial(
            Trial(
                block_index, trial_index, outcome, start_t_s=t0, end_t_s=end,
                method=block.method, condition=block.kind, target_rad=target,
                target_width_rad=math.radians(1.2),
                measures={"elapsed_s": end - onset, "near_misses": nm},
            )
        )  # fmt: skip
        self.t_s = float(t_arr[-1]) + DT_S
        win = visible
        bt = BuiltTrial(
            block_index, trial_index, block.method, block.kind, kind, target, onset, end,
            outcome, nm, t_arr[win], {c: v[win] for c, v in cols.items()},
        )  # fmt: skip
        self.built.append(bt)
        return bt

    def aborted(self, block_index: int, trial_index: int) -> None:
        """A trial row with outcome "aborted" (not analysed)."""
        block = self.protocol.blocks[block_index]
        self.writer.end_trial(
            Trial(block_index, trial_index, "aborted", start_t_s=self.t_s, end_t_s=self.t_s + 1,
                  method=block.method, condition=block.kind)
        )  # fmt: skip
        self.t_s += 1.0

    def answers(self, block_index: int, values: dict[str, str]) -> None:
        now = "2024-01-01T00:00:00+00:00"
        self.writer.append_answers(
            [
                Answer("paper", block_index, item, v, i, now, now)
                for i, (item, v) in enumerate(values.items())
            ]
        )

    def close(self) -> None:
        self.writer.close()


def expected_trial_data(bt: BuiltTrial, protocol: Protocol) -> TrialData:
    """TrialData built from what the test wrote (geometry of protocols/paper.toml:
    10 px/deg, 1 px/dp, cursor 8 dp, target 6 dp -> W = 1.2 deg, tolerance 1.4 deg)."""
    success = bt.outcome == "success"
    return TrialData(
        t_s=bt.t_s,
        q_f_rad=bt.cols["q_f_rad"], dq_f_rad_s=bt.cols["dq_f_rad_s"],
        tau_f_nm=bt.cols["tau_f_nm"], tau_ext_nm=bt.cols["tau_ext_nm"],
        q_r_rad=bt.cols["q_r_rad"], k_nm_rad=bt.cols["k_nm_rad"], d_nm_s_rad=bt.cols["d_nm_s_rad"],
        start_rad=math.radians(protocol.task.start_deg), target_rad=bt.target_rad,
        target_width_rad=math.radians(1.2), in_target_tol_rad=math.radians(1.4),
        dwell_s=protocol.task.dwell_s, timeout_s=protocol.task.timeout_s,
        success=success, completion_s=(bt.end_t_s - bt.onset_t_s) if success else None,
    )  # fmt: skip
