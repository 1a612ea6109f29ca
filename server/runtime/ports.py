"""Ports of the runtime: what the engine needs from the outside world.

The engine never imports the web layer, the trainer or the 3D view; it talks to
them through these small protocols, so each can be replaced by a test double.

Topics published (payloads are JSON-ready dicts, SI units except where a name
says ``_deg``):

- ``"state"``: the live frame, at most 60 Hz: ``t_s, seq, session_id, phase,
  q_r_deg, q_f_deg, k_nm_rad, d_nm_s_rad, tau_f_nm, tau_ext_nm, activations
  (list), emg_rms (list, one per channel), target_deg (or None), trial_index
  (or None), dwell_progress (0..1), emg_t_s`` (timestamp of the newest EMG
  sample reflected in the frame, for latency measurement).
- ``"events"``: task events, trial results, faults, source connection events:
  ``{kind, t_s, session_id, ...}``.
- ``"progress"``: calibration, "repetition X of Y", training progress:
  ``{kind, session_id, ...}`` (e.g. ``{"kind": "training", "method": "M",
  "evaluations": 120, "best_cost": 0.03, "eta_s": 12.0}``).
- ``"session"``: session state changes: ``{session_id, phase, step_index, ...}``.
- ``"health"``: the engine's health once a second (``server.runtime._health``: tick
  p99 and missed deadlines of the last minute, scheduling, level); clinician only.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

TOPICS: tuple[str, ...] = ("state", "events", "progress", "session", "health")


@runtime_checkable
class Publisher(Protocol):
    """Fan-out of live data to clients (implemented by the websockets hub).

    ``publish`` must be thread-safe and must never block: the loop thread calls
    it. The engine additionally decouples every call through a latest-value slot
    (see ``server.runtime._pump.PublishPump``), so a slow implementation delays only
    itself, never the loop.
    """

    def publish(self, topic: str, payload: dict) -> None: ...


class NullPublisher:
    """A publisher that drops everything (CLI runs, tests)."""

    def publish(self, topic: str, payload: dict) -> None:
        return None


@runtime_checkable
class Scene(Protocol):
    """The observer 3D view (``server.viz.scene.ObserverScene``); non-blocking."""

    def update(
        self, q_f_rad: float, q_r_rad: float, tau_ext_nm: float, target_rad: float | None
    ) -> None: ...


ProgressCallback = Callable[[dict[str, Any]], None]


@runtime_checkable
class Trainer(Protocol):
    """Trains method ``"M"`` or ``"B"`` on a recorded dataset; returns the model JSON.

    Runs in a worker thread (never on the loop thread). ``progress_cb`` receives
    dicts such as ``{"evaluations": int, "max_evaluations": int, "best_cost": float,
    "eta_s": float}`` and may be called from any thread.
    """

    def train(self, method: str, dataset: Any, progress_cb: ProgressCallback) -> dict: ...
