"""Ports of the runtime: what the engine needs from the outside world.

The engine never imports the web layer, the trainer or the 3D view; it talks to
them through these small protocols, so each can be replaced by a test double.

Topics published (typed payloads of ``server.runtime.payloads``, each field marked
participant-visible or staff-only; SI units except where a name says ``_deg``):

- ``"state"``: ``StateFrame``, the live frame, at most 60 Hz (cursor, target, cue,
  the controller's q_r, K, D, torques, activations, EMG RMS, ``emg_t_s`` the newest
  EMG sample reflected in the frame, for latency measurement).
- ``"events"``: ``Event`` (task events, trial results, faults, source connection
  events): ``kind, t_s, session_id, block_index, trial_index`` + ``detail``; which
  kinds reach the participant is ``payloads.EVENT_KINDS``.
- ``"progress"``: ``AcquisitionProgress``, ``CalibrationProgress`` or ``StaffProgress``
  (training, signal check ...).
- ``"session"``: ``SessionInfo``, session state changes (phase, activity, plan).
- ``"health"``: ``EngineHealth``, the engine's health once a second
  (``server.runtime._health``); clinician only.

``EngineAPI`` (below) is the engine's own API, implemented by ``Engine``,
``EngineProcess`` and the test doubles; mypy checks that they conform.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from pydantic import BaseModel, ConfigDict

from server.runtime.payloads import EngineStats, Payload, Snapshot

if TYPE_CHECKING:  # only for annotations: the engine modules import this one
    from server.acquisition.keyboard import VirtualEmgInput
    from server.runtime.commands import Command, CommandResult, Role
    from server.storage import Answer

TOPICS: tuple[str, ...] = ("state", "events", "progress", "session", "health")


@runtime_checkable
class Publisher(Protocol):
    """Fan-out of live data to clients (implemented by the websockets hub).

    ``publish`` must be thread-safe and must never block: the loop thread calls
    it. The engine additionally decouples every call through a latest-value slot
    (see ``server.runtime._pump.PublishPump``), so a slow implementation delays only
    itself, never the loop. Payloads are typed (``server.runtime.payloads``): who may
    see each field is part of the type.
    """

    def publish(self, topic: str, payload: Payload) -> None: ...


class NullPublisher:
    """A publisher that drops everything (CLI runs, tests)."""

    def publish(self, topic: str, payload: Payload) -> None:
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

    def train(self, method: str, dataset: Any, progress_cb: ProgressCallback) -> dict[str, Any]: ...


# ----- the engine's API (implemented by Engine, EngineProcess and the tests' doubles) -----

JsonObject = dict[str, Any]
"""A JSON-ready mapping."""

StatsReport = EngineStats
"""Diagnostics for the dashboard and benchmarks (loop timing, counters; a staff payload)."""


class SessionSummary(BaseModel):
    """One stored session as ``EngineAPI.sessions`` lists it."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    session_id: str
    participant_code: str
    created_utc: str
    open: bool = False
    phase: str | None = None  # the open session's phase, None for the others


@runtime_checkable
class EngineAPI(Protocol):
    """What the web layer, the CLI and the tools may ask of an engine.

    ``Engine`` (in-process), ``EngineProcess`` (the same engine in a child process) and
    every test double implement it; ``tests/runtime/test_contract.py`` assigns each to a
    variable of this type, so mypy (``make test``) checks that they conform. Calls come
    from any thread; none of them waits for the loop.
    """

    def start(self) -> None:
        """Start the loop (idempotent)."""
        ...

    def stop(self) -> None:
        """Stop the loop and close the open session (everything stored is committed)."""
        ...

    def handle(self, command: Command, role: Role) -> CommandResult:
        """Apply one command if ``role`` may send it; never raises (refusals are results)."""
        ...

    def snapshot(self, session_id: str | None = None) -> Snapshot:
        """The full state for a (re)connecting client (``session_id``: only if it is open)."""
        ...

    def sessions(self) -> list[SessionSummary]:
        """Every session under the data root; the open one is marked with its phase."""
        ...

    def virtual_input(
        self, session_id: str, msg: VirtualEmgInput | Mapping[str, object] | str | bytes
    ) -> bool:
        """Feed a keyboard/mouse message to the open session's source; False if stale,
        ``ValueError`` if malformed or the session is not open or takes no input."""
        ...

    def store_answers(self, session_id: str, answers: Sequence[Answer]) -> int:
        """Store one questionnaire submission atomically (waits for the commit); returns
        the number of items; ``DuplicateAnswerError`` (a ValueError) when already stored."""
        ...

    def questionnaire_answered(
        self, session_id: str, questionnaire: str, occasion: int | None = None
    ) -> CommandResult:
        """The answers of the waiting questionnaire are stored: the protocol goes on."""
        ...

    def stats(self) -> StatsReport:
        """Loop timing, publisher counters and fault counts."""
        ...
