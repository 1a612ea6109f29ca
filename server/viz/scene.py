"""The observers' live 3D view: our own viser server drawing the Puma links 0-2.

Thread model
------------
- `update()` may be called from any thread (the loop calls it every tick). It
  only stores the latest values under a short lock and wakes the pusher: no
  viser call, no I/O, never blocks on a client. Older values are overwritten
  (latest wins); nothing queues up.
- One pusher thread ("observer-scene-pusher") sends the latest values to viser
  at most `max_rate_hz` times a second (default 30, at most 60), all node
  changes of one frame inside `server.atomic()` so clients apply them together.
  It sleeps while nothing changes. Viser then delivers them to each client from
  its own event-loop thread, one buffer per client, so a slow observer delays
  nobody else.
- `tick(now_s)` is the pusher's step, public so that tests (and callers that
  want to drive it themselves, `autostart=False`) can run it with their own clock.

Viser has no authentication: the server binds 127.0.0.1 only. Remote observers
reach it through `server.viz.relay` behind their token (docs/viz.md).
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import threading
import time
from collections.abc import Callable

import numpy as np
import viser

from ._frame import SceneFrame, ScenePose, SceneStyle, compute_frame
from ._geometry import ArmGeometry, LinkKinematics, arm_geometry
from ._nodes import SceneHandles, build_scene

__all__ = ["MAX_RATE_HZ", "ObserverScene", "SceneConfigError", "ScenePose", "SceneStyle"]

MAX_RATE_HZ = 60.0
DEFAULT_RATE_HZ = 30.0
VISER_HOST = "127.0.0.1"
_DEFAULT_ARC_RAD = math.radians(80.0)

_log = logging.getLogger(__name__)


class SceneConfigError(ValueError):
    """A bad ObserverScene argument; the message names it."""


def _default_robot() -> LinkKinematics:
    from server.dynamics import puma560

    return puma560()


def _quiet() -> contextlib.AbstractContextManager[object]:
    """Drop what viser prints to stdout meanwhile (its logging goes through `logging`)."""
    return contextlib.redirect_stdout(io.StringIO())


def _disable_share_url(server: viser.ViserServer) -> bool:
    """Remove viser's share-URL handlers; True if they are gone.

    Any viser client may send `ShareUrlRequest`, and viser then opens a public
    tunnel (share.viser.studio) to this server: that would bypass our token. The
    relay already drops those messages; this also covers clients on loopback.
    Uses viser internals (checked by tests/viz/test_scene.py).
    """
    from viser import _messages

    handlers = getattr(getattr(server, "_websock_server", None), "_incoming_handlers", None)
    if not isinstance(handlers, dict):
        _log.warning(
            "observer scene: could not disable viser's share URL (viser internals changed)"
        )
        return False
    for message_cls in (_messages.ShareUrlRequest, _messages.ShareUrlDisconnect):
        handlers.pop(message_cls, None)
    return True


def _arc_range(robot: LinkKinematics) -> tuple[float, float]:
    limits = getattr(robot, "limits", None)
    q_min = getattr(limits, "q_min_rad", -_DEFAULT_ARC_RAD)
    q_max = getattr(limits, "q_max_rad", _DEFAULT_ARC_RAD)
    return (float(q_min), float(q_max))


class ObserverScene:
    """Live viser view of the plant (q_f, solid), intent (q_r, ghost), tau_ext and target.

    Args:
        robot: anything with `link_points_m(q_rad) -> (k, 3)` (base, joint 1,
            joint 2, tip); default `server.dynamics.puma560()`. Sampled once here.
        port: viser port on 127.0.0.1; 0 picks a free one. Viser moves on to the
            next port if the given one is busy: read `port` for the real one.
        max_rate_hz: upper bound on pushes per second, 0 < rate <= 60.
        style: sizes, colours and torque-arrow scale.
        clock: monotonic seconds for the pusher thread's rate gate.
        autostart: start the pusher thread; False means the caller calls `tick`.
    """

    def __init__(
        self,
        robot: LinkKinematics | None = None,
        *,
        port: int = 0,
        max_rate_hz: float = DEFAULT_RATE_HZ,
        style: SceneStyle | None = None,
        clock: Callable[[], float] = time.monotonic,
        autostart: bool = True,
        label: str = "impedance-lab observer",
    ) -> None:
        if not (isinstance(max_rate_hz, int | float) and 0.0 < max_rate_hz <= MAX_RATE_HZ):
            raise SceneConfigError(
                f"max_rate_hz: must be in (0, {MAX_RATE_HZ:g}], got {max_rate_hz!r}"
            )
        if not (isinstance(port, int) and 0 <= port <= 65535):
            raise SceneConfigError(f"port: must be an integer in [0, 65535], got {port!r}")
        kinematics = robot if robot is not None else _default_robot()
        self._geometry = arm_geometry(kinematics)
        self._style = style if style is not None else SceneStyle()
        self._period_s = 1.0 / float(max_rate_hz)
        self._clock = clock

        self._lock = threading.Lock()  # guards _latest and _seq
        self._latest: ScenePose | None = None
        self._seq = 0
        self._tick_lock = threading.Lock()  # serialises tick()
        self._pushed_seq = 0
        self._last_push_s: float | None = None
        self._push_count = 0
        self._error_count = 0
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._closed = False

        # viser prints a banner with its own loopback address on start, and a line on stop,
        # whatever `verbose` says: on serve's console that address sat beside the real
        # observer URL (issue 14, defect 10), and it opens nothing from another machine.
        with _quiet():
            self._server = viser.ViserServer(host=VISER_HOST, port=port, label=label)
        try:
            self._handles: SceneHandles = build_scene(
                self._server, self._geometry, self._style, _arc_range(kinematics)
            )
            _disable_share_url(self._server)
        except BaseException:
            with _quiet():
                self._server.stop()
            raise
        self._thread: threading.Thread | None = None
        if autostart:
            self._thread = threading.Thread(
                target=self._run, name="observer-scene-pusher", daemon=True
            )
            self._thread.start()

    # -- public API ---------------------------------------------------------------

    @property
    def port(self) -> int:
        """The loopback port viser actually listens on."""
        return self._server.get_port()

    @property
    def server(self) -> viser.ViserServer:
        """The underlying viser server (scene state, clients); do not add GUI inputs:
        the relay forwards only camera messages from observers."""
        return self._server

    @property
    def geometry(self) -> ArmGeometry:
        """The drawing geometry sampled from the robot model."""
        return self._geometry

    @property
    def max_rate_hz(self) -> float:
        return 1.0 / self._period_s

    @property
    def push_count(self) -> int:
        """Frames pushed to viser so far."""
        return self._push_count

    @property
    def error_count(self) -> int:
        """Pusher-thread frames that failed (logged once)."""
        return self._error_count

    def update(
        self, q_f_rad: float, q_r_rad: float, tau_ext_nm: float, target_rad: float | None
    ) -> None:
        """Store the latest plant angle, intent angle [rad], external torque [N·m] and
        target angle [rad] (None: no target shown). Thread-safe, O(1), non-blocking.
        Non-finite angles leave their link as it was; a non-finite torque hides the arrow."""
        pose = ScenePose(
            float(q_f_rad),
            float(q_r_rad),
            float(tau_ext_nm),
            None if target_rad is None else float(target_rad),
        )
        with self._lock:
            self._latest = pose
            self._seq += 1
        self._wake.set()

    def tick(self, now_s: float) -> bool:
        """Push the latest values if they are new and the last push is at least
        1/max_rate_hz before `now_s` [s]. Returns True if it pushed."""
        with self._tick_lock:
            with self._lock:
                pose, seq = self._latest, self._seq
            if pose is None or seq == self._pushed_seq or self._closed:
                return False
            if self._last_push_s is not None and now_s - self._last_push_s < self._period_s:
                return False
            self._apply(compute_frame(self._geometry, self._style, pose))
            self._pushed_seq = seq
            self._last_push_s = now_s
            self._push_count += 1
            return True

    def close(self) -> None:
        """Stop the pusher and the viser server. Idempotent."""
        with self._tick_lock:
            if self._closed:
                return
            self._closed = True
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        with _quiet():
            self._server.stop()

    def __enter__(self) -> ObserverScene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- internals ----------------------------------------------------------------

    def _apply(self, frame: SceneFrame) -> None:
        h = self._handles
        with self._server.atomic():
            if frame.plant_wxyz is not None:
                h.plant_link2.wxyz = frame.plant_wxyz
            if frame.intent_wxyz is not None:
                h.intent_link2.wxyz = frame.intent_wxyz
            arrow = frame.arrow
            if arrow.visible:
                h.tau_ext.points = np.array([[arrow.start_m, arrow.end_m]], dtype=np.float32)
                h.tau_ext.colors = np.array(arrow.color, dtype=np.uint8)
            h.tau_ext.visible = arrow.visible
            if frame.target_m is not None:
                h.target.position = frame.target_m
            h.target.visible = frame.target_m is not None

    def _run(self) -> None:
        while True:
            self._wake.wait()
            if self._stop.is_set():
                return
            now = self._clock()
            if self._last_push_s is not None:
                wait_s = self._last_push_s + self._period_s - now
                if wait_s > 0.0:
                    if self._stop.wait(wait_s):
                        return
                    continue
            # Clear before reading: an update() after this point sets it again.
            self._wake.clear()
            try:
                self.tick(now)
            except Exception:
                self._error_count += 1
                if self._error_count == 1:
                    _log.exception("observer scene: push failed (further failures counted only)")
