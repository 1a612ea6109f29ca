"""Selecting the EMG source of a session, and the small adapters around sources.

``select_source`` runs on the caller's thread: the source is built and started
(an LSL resolve may block for seconds) without the engine lock; only the swap of the
front end takes it. A source with ``attach_screen`` (the virtual participant) is
given a callable that returns what the participant's page shows now.
"""

from __future__ import annotations

import threading
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from server.runtime._activity import CommandRefusedError
from server.runtime._clock import Clock, MonotonicClock
from server.runtime._config import EngineConfig
from server.runtime._frontend import EmgFrontEnd
from server.runtime._muscle_channels import place_muscles
from server.runtime._sources import SourceFactory
from server.runtime.commands import SelectSource
from server.runtime.ports import Scene
from server.storage import ConnectionEvent, SourceSettings

if TYPE_CHECKING:
    from server.runtime._runner import SessionRunner


@dataclass(frozen=True, slots=True)
class SourceContext:
    """What selecting a source needs of the engine: its seam, clock, settings, data
    folder and the lock that guards the live state (held only for the swap)."""

    factory: SourceFactory
    clock: Clock
    config: EngineConfig
    data_dir: Path
    lock: threading.RLock


class ScenePublisher:
    """Adapts ``Scene.update`` to the Publisher protocol for a PublishPump."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene

    def publish(self, topic: str, payload: dict[str, Any]) -> None:
        self.scene.update(**payload)


def session_dataset(session: Any) -> Any:
    """The default dataset for the Trainer: the session folder, once everything queued
    so far is committed (``server.training.SessionTrainer`` reads it from there)."""
    session.writer.flush()
    return session.store.folder


def screen_of(session: Any) -> Any:
    """A ScreenFn for ``server.participants`` sources: what the page shows now.

    A screen with neither cue nor instruction (the trials' block screen, every tick of
    a block) is returned as the pair (cursor, target) the ScreenFn contract allows: the
    participant reads it as the ScreenView of the same four fields (``as_view``), and a
    pair costs a slice where a frozen ScreenView costs about 1 µs to build
    (tests/runtime/test_select_screen.py: the same reading for either)."""
    from server.participants import ScreenView

    def screen() -> Any:
        v = session.screen
        if v[2] is None and v[3] is None:
            return v[:2]
        cursor, target, cue, instruction = v
        return ScreenView(cursor, target, cue, instruction)

    return screen


def connection_event(s: Any, kind: str, ev: Any) -> None:
    """Store a source connection event and publish it on "events" (as ``source_<kind>``)."""
    t = s.time(ev.t_s) if s.frontend is None or s.frontend.same_clock else None
    try:
        s.writer.connection_event(ConnectionEvent(kind, ev.kind, t, ev.detail))
    except Exception as exc:
        s.faults.record("storage", t or 0.0, str(exc))
    s.emit(f"source_{ev.kind}", t, {"source": kind, "detail": ev.detail}, store=False)


def select_source(ctx: SourceContext, runner: SessionRunner, cmd: SelectSource) -> float:
    """Build, start and swap in the source of ``cmd``; returns the session time."""
    s = runner.session
    if runner.activity is not None and not runner.activity.paused:
        raise CommandRefusedError(f"pause {runner.activity.phase} before changing the source")
    clock = ctx.clock
    # A simulated source's muscles go on the protocol's map unless its settings say.
    placed = place_muscles(cmd.kind, cmd.settings, s.protocol.channels)
    source = ctx.factory(cmd.kind, placed.settings, clock.now, ctx.data_dir)
    if hasattr(source, "attach_screen"):  # a virtual participant looks at the screen
        source.attach_screen(screen_of(s))
    if int(source.n_channels) != s.n_channels:
        raise CommandRefusedError(
            f"source has {source.n_channels} channels; the session records {s.n_channels}"
        )
    source.start()  # may block (LSL resolve): caller's thread, no lock
    cfg = ctx.config
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fe = EmgFrontEnd(
            source,
            cfg.feature_config(source.fs_hz),
            on_raw=s.store_raw,
            on_connection=lambda ev: connection_event(s, cmd.kind, ev),
            stall_timeout_s=cfg.stall_timeout_s,
        )
    threaded = cfg.frontend_thread
    if threaded is None:
        threaded = isinstance(clock, MonotonicClock)
    with ctx.lock:
        old, s.frontend, s.source_kind = s.frontend, fe, cmd.kind
        s.virtual_participant = hasattr(source, "attach_screen")
        fe.watchdog.reset(clock.now())
        t = s.time(clock.now())
        if threaded:
            fe.start_thread(clock, cfg.reader_period_s)
    if old is not None:
        try:
            old.stop()
        except Exception as exc:
            s.faults.record("source", t, f"stopping the old source: {exc}")
    desc = fe.describe()
    muscles = placed.describe()
    record = {"settings": cmd.settings, **desc}
    if muscles is not None:
        record["muscle_channels"] = muscles
    s.writer.set_source(SourceSettings(cmd.kind, record, t))
    notes = [str(w.message) for w in caught]
    if placed.warning is not None:
        notes.append(placed.warning)
    s.emit(
        "source_selected",
        t,
        {
            "source": cmd.kind,
            "features": desc["features"],
            "muscle_channels": muscles,
            "warnings": notes,
        },
    )
    return t
