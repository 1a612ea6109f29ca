"""Test doubles for the engine: a simple controller, a trainer, a recording publisher,
and a scripted participant that drives the keyboard/mouse source from the frames.

The controller returns ``server.intent.StepSignals`` itself (not a copy of its
fields), so a field added to or renamed in the real type reaches these tests.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np

from server.acquisition import (
    ConnectionState,
    EmgChunk,
    EmgSource,
    KeyboardMouseConfig,
    SampleSchedule,
    parse_virtual_emg,
    virtual_drives,
)
from server.intent import StepSignals  # the real type, so the double cannot drift from it
from server.runtime import Role, parse_command
from server.runtime.payloads import Payload
from server.runtime.ports import ProgressCallback


class SimpleController:
    """q_r = gain * (u_flex - u_ext) (channels 8 and 4, mean of the last 8 feature rows)
    through a first-order lag, q_f a first-order lag of q_r.

    ``fail_every`` > 0 raises on every n-th step (fault tests).
    """

    def __init__(self, gain_rad: float = math.radians(80.0), tau_s: float = 0.2) -> None:
        self.gain = gain_rad
        self.a = math.exp(-1e-3 / tau_s)
        self.q_r = self.q_f = 0.0
        self.u = np.zeros(8)
        self._rows: deque[np.ndarray] = deque(maxlen=8)
        self.steps = 0
        self.features = 0
        self.fail_every = 0

    def reset(self, q0_rad: float = 0.0) -> None:
        self.q_r = self.q_f = q0_rad

    def on_features(self, row_norm: np.ndarray) -> None:
        # Mean of the last 8 feature rows (320 ms): smooths the RMS estimation noise.
        self._rows.append(np.asarray(row_norm, dtype=float))
        self.u = np.mean(self._rows, axis=0)
        self.features += 1

    def step(self, tau_ext_nm: float) -> StepSignals:
        self.steps += 1
        if self.fail_every and self.steps % self.fail_every == 0:
            raise RuntimeError("controller failure (test)")
        target = self.gain * (self.u[7] - self.u[3])
        q_r_prev, q_f_prev = self.q_r, self.q_f
        self.q_r = self.a * self.q_r + (1 - self.a) * target
        self.q_f = self.a * self.q_f + (1 - self.a) * self.q_r + 2e-6 * tau_ext_nm
        return StepSignals(
            q_r_rad=self.q_r,
            dq_r_rad_s=(self.q_r - q_r_prev) / 1e-3,
            q_f_rad=self.q_f,
            dq_f_rad_s=(self.q_f - q_f_prev) / 1e-3,
            tau_r_nm=0.0,
            tau_f_nm=5.0 * (self.q_r - self.q_f),
            tau_ext_nm=tau_ext_nm,
            k_nm_rad=5.0,
            d_nm_s_rad=0.1,
            activations=(float(self.u[3]), float(self.u[7])),
        )


class FakeTrainer:
    """Returns a model JSON at once, reporting progress twice."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, Any]] = []

    def train(self, method: str, dataset: Any, progress_cb: ProgressCallback) -> dict[str, Any]:
        self.calls.append((method, dataset))
        progress_cb({"evaluations": 1, "max_evaluations": 2, "best_cost": 0.5, "eta_s": 1.0})
        progress_cb({"evaluations": 2, "max_evaluations": 2, "best_cost": 0.1, "eta_s": 0.0})
        return {"method": method, "training_max_abs_tau_f_nm": 20.0}


class Recorder:
    """A Publisher that keeps everything (use with synchronous publishing).

    Items are kept in their wire form (``Payload.to_wire``: what a clinician receives),
    so tests read them as dicts."""

    def __init__(self) -> None:
        self.items: list[tuple[str, dict[str, Any]]] = []
        self.payloads: list[tuple[str, Payload]] = []  # as published (typed)
        self.last_state: dict[str, Any] | None = None

    def publish(self, topic: str, payload: Payload) -> None:
        wire = payload.to_wire()
        self.items.append((topic, wire))
        self.payloads.append((topic, payload))
        if topic == "state":
            self.last_state = wire

    def of(self, topic: str, kind: str | None = None) -> list[dict[str, Any]]:
        return [p for t, p in self.items if t == topic and (kind is None or p.get("kind") == kind)]


class Hand:
    """A scripted participant: reads the newest frame, sends keyboard/mouse messages.

    Calibration: full flexion / extension as instructed; acquisition: follows the cue;
    reaching: a proportional-integral correction of the cursor towards the target.
    """

    def __init__(self, engine: Any, recorder: Recorder) -> None:
        self.engine = engine
        self.rec = recorder
        self.seq = 0
        self.wrist = 0.0
        self.gain = 0.0003

    def act(self) -> None:
        runner = self.engine.runner
        f = self.rec.last_state
        if runner is None or f is None or runner.session.frontend is None:
            return
        act = runner.activity
        if getattr(act, "awaiting_task_shown", False):  # like the page once it shows the task
            self.engine.handle(
                parse_command({"type": "task_shown", "trial_index": act.trial_index}),
                Role.PARTICIPANT,
            )
        phase = f.get("phase")
        instr = f.get("instruction") or ""
        w = 0.0
        if phase == "calibration":
            w = 1.0 if instr == "flexion" else (-1.0 if instr == "extension" else 0.0)
        elif phase == "acquisition":
            w = (f.get("cue_deg") or 0.0) / 80.0
        elif phase == "block":
            target = f.get("target_deg")
            goal = 0.0 if target is None else target
            # Feedforward (q ~ 78 deg * wrist with SineSource, SimpleController) plus a slow
            # integral correction, clipped (anti-windup).
            err = goal - (f.get("q_f_deg") or 0.0) if target is not None else 0.0
            self.wrist = float(np.clip(self.wrist + self.gain * err, -0.1, 0.1))
            w = goal / 78.0 + self.wrist
        self.seq += 1
        msg = {"type": "virtual_emg", "wrist": float(np.clip(w, -1, 1)), "cocontraction": 0.0}
        self.engine.virtual_input(runner.session.session_id, {**msg, "seq": self.seq})

    def run(self, engine: Any, seconds: float, every_ticks: int = 5) -> None:
        n = round(seconds * engine.config.tick_hz)
        for _ in range(0, n, every_ticks):
            engine.run_ticks(every_ticks)
            self.act()


class SineSource(EmgSource):
    """A noise-free EMG source on the engine's clock, driven like the keyboard source.

    Every channel is a 50 Hz sine sampled at 200 Hz (samples A·(0, 1, 0, -1)), whose
    amplitude follows the drives of ``update(msg)`` (``virtual_drives``: extensor on
    channel 4, flexor on channel 8; other channels a small constant), so the RMS
    features are deterministic. ``stalled = True`` makes ``read`` deliver nothing (the
    samples due are lost); ``held = True`` delivers nothing now and all of them, with
    their own times, at the first read after it (late but whole: a starved reader).
    ``measured_angle`` = 60 deg * wrist (rad), like a goniometer.
    """

    def __init__(self, clock: Any, gain: float = 40.0) -> None:
        super().__init__(clock)
        self._cfg = KeyboardMouseConfig()
        self._gain = gain
        self._drives = np.array([self._cfg.rest_drive, self._cfg.rest_drive])
        self._schedule: SampleSchedule | None = None
        self.stalled = False
        self.held = False
        self.measured_angle: float = 0.0
        self.last_seq = -1

    fs_hz = 200.0
    n_channels = 8
    channel_names = tuple(f"ch{i + 1}" for i in range(8))

    def describe(self) -> dict[str, Any]:
        return {"kind": "sine-test", "time_base": "source clock"}

    def start(self) -> None:
        self._schedule = SampleSchedule(self.fs_hz, self._clock())
        self._transition(ConnectionState.STREAMING, "connected", "sine test source")

    def update(self, msg: dict[str, Any]) -> bool:
        m = parse_virtual_emg(msg)
        if m.seq <= self.last_seq:
            return False
        self.last_seq = m.seq
        self._drives = virtual_drives(m.wrist, m.cocontraction, self._cfg)
        self.measured_angle = math.radians(60.0) * m.wrist
        return True

    def read(self) -> EmgChunk:
        assert self._schedule is not None
        if self.held:
            return EmgChunk.empty(8)
        idx = self._schedule.take(self._clock())
        if self.stalled:
            return EmgChunk.empty(8)
        carrier = np.sin(0.5 * math.pi * idx)  # 50 Hz at 200 Hz: 0, 1, 0, -1, ...
        amp = np.full(8, 2.0)
        amp[3] = self._gain * self._drives[0]
        amp[7] = self._gain * self._drives[1]
        return EmgChunk(self._schedule.times(idx), carrier[:, None] * amp[None, :])

    def stop(self) -> None:
        self._transition(ConnectionState.STOPPED, "stopped")
