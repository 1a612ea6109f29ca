"""Websockets over a real uvicorn (ephemeral port) and the ``websockets`` client.

A client that stops reading must not delay the others: the hub keeps a latest-value
slot and a drop-oldest queue per client, so the stuck client's buffers stay bounded
and a reading client receives everything promptly.
"""

from __future__ import annotations

import asyncio
import json
import socket
import threading

import pytest
import websockets
from fastapi.testclient import TestClient

from server.api import create_app

from ._support import fake_engine_factory, make_session, make_settings, serve, wait_until
from ._support import msg as staff


@pytest.fixture
def live(tmp_path):
    holder: dict = {}
    app = create_app(
        make_settings(tmp_path, allowed_hosts=("127.0.0.1",), ws_queue_max=32),
        engine_factory=fake_engine_factory(holder),
    )
    svc = app.state.services
    make_session(svc.data_root, "S1")
    with serve(app) as port:
        yield svc, holder["engine"], port


async def _recv_until(ws, pred, timeout_s: float) -> dict:
    async def loop() -> dict:
        while True:
            msg = json.loads(await ws.recv())
            if pred(msg):
                return msg

    return await asyncio.wait_for(loop(), timeout_s)


def _stuck_client(port: int, path: str, origin: str) -> socket.socket:
    """A websocket client that completes the handshake and then never reads again
    (a frozen tab): only the kernel's buffers (small receive buffer) stand between it
    and the server, which must then stop writing to it."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect(("127.0.0.1", port))
    sock.sendall(
        f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
        "Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
        f"Sec-WebSocket-Version: 13\r\nOrigin: {origin}\r\n\r\n".encode()
    )
    head = b""
    while b"\r\n\r\n" not in head:
        head += sock.recv(1)  # byte by byte: nothing after the headers is consumed
    assert head.startswith(b"HTTP/1.1 101"), head
    return sock


@pytest.mark.timeout(60)
def test_stuck_client_does_not_delay_a_reading_client(live) -> None:
    svc, _, port = live
    base = f"ws://127.0.0.1:{port}"
    origin = f"http://127.0.0.1:{port}"
    tokens = [svc.links.create("observer", None).token for _ in range(2)]
    pad = "x" * 32_768  # big frames fill the stuck client's socket buffers quickly

    async def main() -> tuple[list[int], dict]:
        stuck = _stuck_client(port, f"/ws/observer/{tokens[0]}", origin)
        good = await websockets.connect(
            f"{base}/ws/observer/{tokens[1]}", origin=origin, max_size=None
        )
        await _recv_until(good, lambda m: m["type"] == "snapshot", 5)

        got = [0]
        lag = [0]

        def producer() -> None:
            # Paced by the reading client (at most 8 ahead), like a 60 Hz loop would be;
            # the stuck client cannot slow this down.
            for i in range(400):
                assert wait_until(lambda i=i: got[0] >= i - 8, timeout_s=10.0)
                lag[0] = max(lag[0], i - got[0])
                svc.hub.publish("events", staff({"kind": "bulk", "i": i, "pad": pad}))
                svc.hub.publish("state", staff({"i": i, "pad": pad}))
            svc.hub.publish("events", staff({"kind": "marker"}))

        thread = threading.Thread(target=producer)
        thread.start()
        while True:
            msg = await _recv_until(good, lambda m: m["type"] in ("events", "dropped"), 15)
            if msg["type"] == "events" and msg["data"]["kind"] == "marker":
                break
            got[0] += msg["type"] == "events"
        thread.join()
        stats = svc.hub.stats()
        ch = next(c for c in svc.hub.channels if c.key == tokens[0])
        stats["stuck"] = (ch.pending, ch.dropped_total, ch.sent)
        await good.close()
        stuck.close()
        return got, stats

    got, stats = asyncio.run(main())
    # The reading client received every item although the other client was stuck:
    assert got[0] == 400
    # The stuck client's channel dropped the overflow instead of buffering it: only what
    # the kernel's socket buffers took (a few MB) was sent, the rest is bounded (32 + slot).
    pending, dropped, sent = stats["stuck"]
    assert pending <= 32 + 1 + 1  # queue + state slot + one control message
    assert dropped > 0 and sent + dropped + pending >= 400


@pytest.mark.timeout(60)
def test_reconnect_gets_the_full_state_after_a_drop(live) -> None:
    svc, engine, port = live
    engine.open("S1", phase="block", trial_index=3)
    token = svc.links.create("observer", None).token
    url = f"ws://127.0.0.1:{port}/ws/observer/{token}"
    origin = f"http://127.0.0.1:{port}"

    async def main() -> tuple[dict, dict]:
        ws = await websockets.connect(url, origin=origin)
        first = await _recv_until(ws, lambda m: m["type"] == "snapshot", 5)
        ws.transport.abort()  # the network drops
        engine.snap["trial_index"] = 4
        ws = await websockets.connect(url, origin=origin)
        second = await _recv_until(ws, lambda m: m["type"] == "snapshot", 5)
        await ws.close()
        return first, second

    first, second = asyncio.run(main())
    assert first["data"]["trial_index"] == 3 and second["data"]["trial_index"] == 4
    assert second["seq"]["state"] >= first["seq"]["state"]


@pytest.mark.timeout(60)
def test_protocol_level_size_limit_and_origin(live) -> None:
    svc, _, port = live
    token = svc.links.create("observer", None).token
    url = f"ws://127.0.0.1:{port}/ws/observer/{token}"

    async def main() -> tuple[int | None, str]:
        try:
            await websockets.connect(url, origin="http://evil.example")
            refused = "no"
        except websockets.exceptions.InvalidStatus as exc:
            refused = str(exc.response.status_code)
        ws = await websockets.connect(url, origin=f"http://127.0.0.1:{port}", max_size=None)
        await _recv_until(ws, lambda m: m["type"] == "snapshot", 5)
        await ws.send(json.dumps({"type": "ping", "pad": "x" * 400_000}))  # > ws_max_size
        with pytest.raises(websockets.exceptions.ConnectionClosed):
            await _recv_until(ws, lambda m: False, 5)
        return ws.close_code, refused

    code, refused = asyncio.run(main())
    assert code == 1009 and refused == "403"


def test_lifespan_starts_and_stops_the_engine(tmp_path) -> None:
    holder: dict = {}
    app = create_app(make_settings(tmp_path), engine_factory=fake_engine_factory(holder))
    with TestClient(app):
        engine = holder["engine"]
        assert engine.started and not engine.stopped
    assert engine.stopped
