"""ObserverScene against a real viser server and a real websocket client."""

from __future__ import annotations

import asyncio
import math
import socket
import time

import numpy as np
import pytest
import websockets
from scipy.spatial.transform import Rotation

from server.dynamics import puma560
from server.viz._nodes import (
    NODE_ARC,
    NODE_INTENT_LINK2,
    NODE_LINK1,
    NODE_PEDESTAL,
    NODE_PLANT_LINK2,
    NODE_TARGET,
    NODE_TAU_EXT,
)
from server.viz.scene import ObserverScene, SceneConfigError

from ._wire import VISER_SUBPROTOCOL, by_name, has_replay_done, recv_frames_until, wait_until

# DH closed form of the Puma 560 tip, reference/puma560.md (see test_geometry.py).
D1_M, A2_M = 0.67183, 0.4318


def dh_link_direction(q: float) -> np.ndarray:
    return np.array([math.cos(q), 0.0, math.sin(q)])


def local_x_in_world(wxyz) -> np.ndarray:
    w, x, y, z = wxyz
    return Rotation.from_quat([x, y, z, w]).apply([1.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def robot():
    return puma560()


@pytest.fixture
def manual_scene(robot):
    scene = ObserverScene(robot, autostart=False)
    yield scene
    scene.close()


def _url(scene: ObserverScene) -> str:
    return f"ws://127.0.0.1:{scene.port}/"


def test_backlog_contains_the_puma_nodes(manual_scene) -> None:
    async def body() -> list[dict]:
        async with websockets.connect(_url(manual_scene), subprotocols=[VISER_SUBPROTOCOL]) as ws:
            assert ws.subprotocol == VISER_SUBPROTOCOL
            frames = await recv_frames_until(ws, has_replay_done)
            return [m for f in frames for m in f]

    messages = asyncio.run(body())
    for type_, name in [
        ("CylinderMessage", NODE_PEDESTAL),
        ("CylinderMessage", NODE_LINK1),
        ("FrameMessage", NODE_PLANT_LINK2),
        ("BoxMessage", f"{NODE_PLANT_LINK2}/body"),
        ("FrameMessage", NODE_INTENT_LINK2),
        ("BoxMessage", f"{NODE_INTENT_LINK2}/body"),
        ("LineSegmentsMessage", NODE_ARC),
        ("IcosphereMessage", NODE_TARGET),
        ("ArrowMessage", NODE_TAU_EXT),
    ]:
        assert by_name(messages, type_, name), f"missing {type_} {name}"
    # The ghost is translucent, the plant solid; the link is as long as a2.
    plant_box = by_name(messages, "BoxMessage", f"{NODE_PLANT_LINK2}/body")[0]["props"]
    ghost_box = by_name(messages, "BoxMessage", f"{NODE_INTENT_LINK2}/body")[0]["props"]
    assert plant_box["opacity"] is None
    assert 0.0 < ghost_box["opacity"] < 1.0
    assert plant_box["dimensions"][0] == pytest.approx(A2_M, abs=1e-9)
    # The pedestal reaches from the floor to joint 2 (d1).
    pedestal = by_name(messages, "CylinderMessage", NODE_PEDESTAL)[0]["props"]
    assert pedestal["height"] == pytest.approx(D1_M, abs=1e-9)


def test_update_moves_links_in_one_atomic_frame(manual_scene) -> None:
    q_f, q_r, tau, target = 0.5, -0.3, 12.0, 0.8

    async def body() -> list[dict]:
        async with websockets.connect(_url(manual_scene), subprotocols=[VISER_SUBPROTOCOL]) as ws:
            await recv_frames_until(ws, has_replay_done)
            manual_scene.update(q_f, q_r, tau, target)
            assert manual_scene.tick(100.0)
            frames = await recv_frames_until(
                ws, lambda ms: bool(by_name(ms, "SetOrientationMessage", NODE_PLANT_LINK2))
            )
            return frames[-1]

    frame = asyncio.run(body())
    # Everything of one push arrives in one websocket frame (server.atomic()).
    plant = by_name(frame, "SetOrientationMessage", NODE_PLANT_LINK2)
    intent = by_name(frame, "SetOrientationMessage", NODE_INTENT_LINK2)
    assert plant and intent
    np.testing.assert_allclose(
        local_x_in_world(plant[0]["wxyz"]), dh_link_direction(q_f), atol=1e-9
    )
    np.testing.assert_allclose(
        local_x_in_world(intent[0]["wxyz"]), dh_link_direction(q_r), atol=1e-9
    )
    target_pos = by_name(frame, "SetPositionMessage", NODE_TARGET)[0]["position"]
    np.testing.assert_allclose(
        target_pos, (A2_M * math.cos(target), 0.0, D1_M + A2_M * math.sin(target)), atol=1e-9
    )
    visibility = {
        m["name"]: m["visible"] for m in frame if m["type"] == "SetSceneNodeVisibilityMessage"
    }
    assert visibility == {NODE_TAU_EXT: True, NODE_TARGET: True}
    assert by_name(frame, "SceneNodeUpdateMessage", NODE_TAU_EXT), "arrow points not updated"


def test_zero_torque_and_no_target_hide_their_nodes(manual_scene) -> None:
    manual_scene.update(0.1, 0.1, 20.0, 0.5)
    assert manual_scene.tick(0.0)
    handles = manual_scene._handles  # viser's own server-side node state
    assert handles.tau_ext.visible and handles.target.visible
    manual_scene.update(0.1, 0.1, 1e-4, None)
    assert manual_scene.tick(1.0)
    assert not handles.tau_ext.visible
    assert not handles.target.visible


@pytest.mark.parametrize("rate_hz", [10.0, 30.0, 60.0])
def test_rate_limit_with_injected_clock(robot, rate_hz: float) -> None:
    scene = ObserverScene(robot, max_rate_hz=rate_hz, autostart=False)
    try:
        step_s, n = 1e-3, 1000  # 1000 updates over 1 s, as a 1 kHz loop would make them
        pushes = 0
        for i in range(n):
            scene.update(0.001 * i, 0.0, 0.0, None)
            pushes += scene.tick(i * step_s)
        duration_s = n * step_s
        assert pushes <= rate_hz * duration_s
        # Not starving either: every interval is at most one period plus one tick.
        assert pushes >= math.floor(duration_s / (1.0 / rate_hz + step_s))
        assert scene.push_count == pushes
        # Latest wins: one more tick after a period pushes the last update.
        assert scene.tick(duration_s + 1.0 / rate_hz)
        np.testing.assert_allclose(
            local_x_in_world(scene._handles.plant_link2.wxyz),
            dh_link_direction(0.001 * (n - 1)),
            atol=1e-9,
        )
        assert not scene.tick(duration_s + 10.0), "nothing new: no push"
    finally:
        scene.close()


def test_background_pusher_respects_the_rate(robot) -> None:
    rate_hz = 30.0
    last_q = 0.777
    with ObserverScene(robot, max_rate_hz=rate_hz) as scene:

        async def body() -> float:
            async with websockets.connect(_url(scene), subprotocols=[VISER_SUBPROTOCOL]) as ws:
                await recv_frames_until(ws, has_replay_done)
                t0 = time.monotonic()
                for i in range(1000):
                    scene.update(0.0005 * i, 0.0, 0.0, None)
                scene.update(last_q, 0.0, 0.0, None)

                def shows_last(ms: list[dict]) -> bool:
                    o = by_name(ms, "SetOrientationMessage", NODE_PLANT_LINK2)
                    return bool(o) and np.allclose(
                        local_x_in_world(o[0]["wxyz"]), dh_link_direction(last_q), atol=1e-9
                    )

                await recv_frames_until(ws, shows_last)
                return time.monotonic() - t0

        elapsed_s = asyncio.run(body())
        assert 1 <= scene.push_count <= rate_hz * elapsed_s + 1
        assert scene.error_count == 0


@pytest.mark.parametrize("rate", [0.0, -5.0, 60.5, math.nan, math.inf])
def test_rejects_bad_rates(robot, rate: float) -> None:
    with pytest.raises(SceneConfigError, match="max_rate_hz"):
        ObserverScene(robot, max_rate_hz=rate)


def test_close_stops_viser_and_ignores_later_updates(robot) -> None:
    scene = ObserverScene(robot)
    port = scene.port
    scene.close()
    scene.close()  # idempotent
    scene.update(0.2, 0.2, 1.0, None)
    assert not scene.tick(1e9)

    def refused() -> bool:
        with socket.socket() as s:
            return s.connect_ex(("127.0.0.1", port)) != 0

    assert wait_until(refused, timeout_s=5.0)


def test_share_url_requests_are_not_handled(manual_scene) -> None:
    # A ShareUrlRequest from any client would make viser open a public tunnel.
    from viser import _messages

    handlers = manual_scene.server._websock_server._incoming_handlers
    assert _messages.ShareUrlRequest not in handlers
    assert _messages.ShareUrlDisconnect not in handlers
    assert _messages.GuiUpdateMessage in handlers  # the live registry, other handlers kept


def test_viser_prints_nothing_on_start_and_stop(robot, capsys) -> None:
    """Issue 14, defect 10: serve's console showed viser's banner with its loopback port
    beside the observer URL; the observers' address is the relay's alone."""
    scene = ObserverScene(robot, autostart=False)
    port = scene.port
    scene.close()
    out = capsys.readouterr().out
    assert str(port) not in out and "viser" not in out, out
