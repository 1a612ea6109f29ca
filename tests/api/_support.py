"""Shared helpers of the API tests: settings, an engine double, sessions, logins, a live server.

``FakeEngine`` stands in for ``server.runtime.Engine`` where a test is about the web
layer only (roles, CSRF, websockets); tests that exercise the whole stack use the real
Engine (``real_engine_factory``), with a trivial controller and trainer because those
are not what these tests check.
"""

from __future__ import annotations

import contextlib
import re
import socket
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import msgspec
import numpy as np
import uvicorn

from server.acquisition.keyboard import VirtualEmgInput
from server.api import Settings
from server.intent import StepSignals  # the real type: the double cannot drift from it
from server.protocol import load_protocol
from server.runtime.commands import Command, CommandResult, Role, is_allowed
from server.runtime.payloads import EngineStats, Snapshot, StaffMessage
from server.runtime.ports import ProgressCallback, SessionSummary, StatsReport
from server.storage import Answer, DataRoot

DATA = Path(__file__).resolve().parents[1] / "data" / "api"
PROTOCOLS = DATA / "protocols"
PASSWORD = "correct horse battery staple"


def make_settings(tmp_path: Path, **overrides: Any) -> Settings:
    """Settings for tests: a temporary data root, no viser, cheap argon2 (test speed only)."""
    values: dict[str, Any] = {
        "data_dir": tmp_path / "data",
        "protocols_dir": PROTOCOLS,
        "viser_enabled": False,
        "allowed_hosts": ("testserver",),
        "argon2_time_cost": 1,
        "argon2_memory_kib": 8192,
        "argon2_parallelism": 1,
        # Test engines run at normal scheduling: several at SCHED_FIFO (serve's default)
        # would compete with each other and with a benchmark on the same CPUs.
        "realtime_priority": None,
    }
    values.update(overrides)
    return Settings(**values)


def make_session(root: DataRoot, session_id: str, code: str = "P01") -> None:
    """A session folder with the e2e protocol stored (what the engine's create does)."""
    if code not in root.participants():
        root.add_participant(code)
    store = root.create_session(session_id, code)
    with store.writer() as w:
        w.set_protocol(load_protocol(PROTOCOLS / "e2e.toml").resolved(), wait=True)


class FakeEngine:
    """Engine double: records what it is asked; its snapshot is ``self.snap``."""

    def __init__(self, root: DataRoot) -> None:
        self.root = root
        self.handled: list[tuple[Command, str]] = []
        self.virtual: list[tuple[str, object]] = []
        self.answered: list[tuple[str, str, int | None]] = []
        self.stored: list[tuple[str, list[Answer]]] = []  # store_answers calls
        self.snap: dict[str, Any] = {"open": False, "phase": "idle"}
        self.started = False
        self.stopped = False
        self.refuse_virtual = False

    def open(self, session_id: str, **extra: Any) -> None:
        self.snap = {"open": True, "session_id": session_id, "phase": "ready", **extra}

    def start(self) -> None:
        self.started = True

    def stop(self) -> None:
        self.stopped = True

    def snapshot(self, session_id: str | None = None) -> Snapshot:
        """``self.snap`` as the typed snapshot (a key no field classifies is an error)."""
        if session_id is not None and self.snap.get("session_id") != session_id:
            return Snapshot(open=False, session_id=session_id, phase="idle")
        return msgspec.convert(self.snap, Snapshot)

    def handle(self, command: Command, role: Role | str) -> CommandResult:
        if not is_allowed(role, command.type):
            return CommandResult(ok=False, message=f"role {role} may not send {command.type}")
        self.handled.append((command, str(role)))
        if command.type in ("decline_questionnaire", "skip_questionnaire"):
            self.snap["questionnaire"] = None  # the protocol goes on, as the engine's does
        return CommandResult(ok=True, message=f"{command.type} done")

    def virtual_input(
        self, session_id: str, msg: VirtualEmgInput | Mapping[str, object] | str | bytes
    ) -> bool:
        if self.refuse_virtual or self.snap.get("session_id") != session_id:
            raise ValueError(f"session {session_id!r} is not open")
        self.virtual.append((session_id, msg))
        return True

    def sessions(self) -> list[SessionSummary]:
        return [
            SessionSummary(
                session_id=s.session_id,
                participant_code=s.participant_code,
                created_utc=s.created_utc,
            )
            for s in self.root.list_sessions()
        ]

    def stats(self) -> StatsReport:
        return EngineStats()

    def store_answers(self, session_id: str, answers: Sequence[Answer]) -> int:
        """Like ``Engine.store_answers`` for a session it has not open: a short-lived
        writer (DuplicateAnswerError on a second submission); records the call."""
        self.stored.append((session_id, list(answers)))
        with self.root.open_session(session_id).writer() as writer:
            return int(writer.append_answers(answers, wait=True).result())

    def questionnaire_answered(
        self, session_id: str, q: str, occasion: int | None = None
    ) -> CommandResult:
        self.answered.append((session_id, q, occasion))
        self.snap["questionnaire"] = None
        return CommandResult(ok=True, message="questionnaire recorded")


class GatedEngine(FakeEngine):
    """``handle`` of a ``gated_type`` command waits for ``gate`` (in the server's thread
    pool) and sets ``entered`` first: a command held mid-handle while a test cuts its
    socket (tests/api/test_ws_resend.py, tests/web/test_resend.py)."""

    def __init__(self, root: DataRoot, gated_type: str) -> None:
        super().__init__(root)
        self.gated_type = gated_type
        self.gate = threading.Event()
        self.entered = threading.Event()

    def handle(self, command: Command, role: Role | str) -> CommandResult:
        if command.type == self.gated_type:
            self.entered.set()
            assert self.gate.wait(120.0), "the test never opened the gate"
        return super().handle(command, role)


def msg(fields: dict[str, object]) -> StaffMessage:
    """A typed payload whose wire form is ``fields`` (plus ``session_id``)."""
    sid = fields.get("session_id")
    rest = {k: v for k, v in fields.items() if k != "session_id"}
    return StaffMessage(session_id=sid if isinstance(sid, str) else None, detail=rest)


def fake_engine_factory(holder: dict[str, Any]) -> Callable[..., FakeEngine]:
    def factory(settings: Settings, root: DataRoot, hub: Any, scene: Any) -> FakeEngine:
        engine = holder["engine"] = FakeEngine(root)
        return engine

    return factory


def login(client: Any, user: str = "admin", password: str = PASSWORD) -> str:
    """Log ``client`` in through the form; returns the session's CSRF token."""
    page = client.get("/login")
    csrf = re.search(r'name="csrf_token" value="([^"]+)"', page.text)
    assert csrf is not None, "login form has a CSRF field"
    resp = client.post(
        "/login",
        data={"username": user, "password": password, "csrf_token": csrf.group(1)},
        follow_redirects=False,
    )
    assert resp.status_code == 303, resp.text
    return str(client.get("/api/me").json()["csrf_token"])


def wait_until(condition: Callable[[], bool], timeout_s: float = 10.0) -> bool:
    """Bounded poll of ``condition`` (Event.wait as the pause; no time.sleep)."""
    pause = threading.Event()
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        pause.wait(0.005)
    return True


@contextlib.contextmanager
def serve(app: Any) -> Iterator[int]:
    """Run ``app`` (lifespan included) on a real uvicorn on an ephemeral loopback port."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    config = uvicorn.Config(app, log_level="warning", ws_max_size=256 * 1024, lifespan="on")
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    try:
        if not wait_until(lambda: server.started, timeout_s=20.0):
            raise RuntimeError("uvicorn did not start within 20 s")
        yield port
    finally:
        server.should_exit = True
        thread.join(timeout=20.0)
        sock.close()


# ----- doubles for the real engine's seams (controller and trainer) -------------------------


class FollowerController:
    """Test controller: q_r = gain * (flexor - extensor) of the normalised features
    (rad), smoothed over feature updates (``smooth`` per 40 ms row, since synthetic EMG
    RMS is noisy); the plant q_f follows q_r with a first-order lag ``tau_s`` at 1 ms."""

    def __init__(self, model: dict[str, Any]) -> None:
        self.gain_rad = np.radians(float(model.get("gain_deg", 60.0)))
        self.tau_s = float(model.get("tau_s", 0.05))
        self.flex = int(model.get("flexor_index", 7))
        self.ext = int(model.get("extensor_index", 3))
        self.smooth = float(model.get("smooth", 0.05))
        self.q_r = self.q_f = 0.0
        self.u = 0.0

    def reset(self, q0_rad: float = 0.0) -> None:
        self.q_r = self.q_f = float(q0_rad)

    def on_features(self, row_norm: np.ndarray) -> None:
        u = float(row_norm[self.flex] - row_norm[self.ext])
        self.u += self.smooth * (u - self.u)

    def step(self, tau_ext_nm: float) -> StepSignals:
        dt = 0.001
        q_r = float(np.clip(self.gain_rad * self.u, -1.3, 1.3))
        dq_r = (q_r - self.q_r) / dt
        self.q_r = q_r
        dq_f = (self.q_r - self.q_f) / self.tau_s
        self.q_f += dq_f * dt
        return StepSignals(
            q_r_rad=q_r,
            dq_r_rad_s=dq_r,
            q_f_rad=self.q_f,
            dq_f_rad_s=dq_f,
            tau_r_nm=0.0,
            tau_f_nm=5.0 * (q_r - self.q_f),
            tau_ext_nm=tau_ext_nm,
            k_nm_rad=50.0,
            d_nm_s_rad=1.0,
            activations=(0.0, 0.0),
        )


class InstantTrainer:
    """Trainer port double: reports two progress steps and returns a follower model."""

    def train(self, method: str, dataset: Any, progress_cb: ProgressCallback) -> dict[str, Any]:
        for n in (5, 10):
            progress_cb(
                {"evaluations": n, "max_evaluations": 10, "best_cost": 1.0 / n, "eta_s": 0.0}
            )
        return {
            "kind": "test_follower",
            "method": method,
            "gain_deg": 250.0,
            "training_max_abs_tau_f_nm": 20.0,
        }


def real_engine_factory(settings: Settings, root: DataRoot, hub: Any, scene: Any) -> Any:
    """The real Engine with the test controller and trainer plugged into its seams."""
    from server.runtime import Engine

    return Engine(
        settings,
        root,
        hub,
        scene=scene,
        controller_factory=FollowerController,
        trainer=InstantTrainer(),
        dataset_builder=lambda session: {"test": True},
    )
