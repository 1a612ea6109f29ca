"""One websocket client's outbound buffers and its sender task (event-loop side).

- ``state`` frames: a latest-value slot. A client that is slower than 60 Hz
  receives the newest frame whenever it can take one; the frames in between
  are skipped (counted in ``state_skipped``), never queued.
- ``events``, ``progress``, ``session``: a bounded queue that drops the OLDEST
  item when full. The count of dropped items is sent to the client before the
  next queued item: ``{"type": "dropped", "counts": {"events": 3}, "total": 3}``.
- control messages (ping, command results, errors) go first, in a small
  bounded queue of their own.

A slow or stuck client only ever blocks its own sender task: the hub's fan-out
just writes into these buffers.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections import deque
from collections.abc import Awaitable, Callable
from typing import Any

from server.api._views import View
from server.runtime.payloads import Payload, encode_json

CONTROL_MAX = 64


class Outbound:
    """A published item with its topic sequence number; encodes once per view."""

    __slots__ = ("_encoded", "payload", "seq", "topic")

    def __init__(self, topic: str, seq: int, payload: Payload) -> None:
        self.topic = topic
        self.seq = seq
        self.payload = payload
        self._encoded: dict[int, str | None] = {}

    def encode(self, view: View) -> str | None:
        key = id(view)
        if key not in self._encoded:
            data = view(self.topic, self.payload)
            self._encoded[key] = (
                None
                if data is None
                else encode_json({"type": self.topic, "seq": self.seq, "data": data}).decode()
            )
        return self._encoded[key]


class Channel:
    """Outbound side of one client. ``send`` writes one text frame (awaitable)."""

    def __init__(
        self,
        send: Callable[[str], Awaitable[None]],
        view: View,
        *,
        role: str,
        key: str = "",
        queue_max: int = 256,
        reserved: bool = False,
    ) -> None:
        self._send = send
        self.view = view
        self.role = role
        self.key = key  # link token or web-session key, for targeted closing
        self.reserved = reserved  # admitted from reserved capacity (``_admission``)
        self.queue_max = int(queue_max)
        self._state: str | None = None
        self._queue: deque[tuple[str, str]] = deque()
        self._control: deque[str] = deque(maxlen=CONTROL_MAX)
        self._dropped: dict[str, int] = {}
        self._wake = asyncio.Event()
        self._closed = False
        self.close_code: int | None = None
        self.on_close: Callable[[int], Any] | None = None
        self.sent = 0
        self.state_skipped = 0
        self.dropped_total = 0

    # -- producers (event loop thread) ---------------------------------------------

    def offer(self, msg: Outbound) -> None:
        if self._closed:
            return
        text = msg.encode(self.view)
        if text is None:
            return
        if msg.topic == "state":
            if self._state is not None:
                self.state_skipped += 1
            self._state = text
        else:
            if len(self._queue) >= self.queue_max:
                old_topic, _ = self._queue.popleft()
                self._dropped[old_topic] = self._dropped.get(old_topic, 0) + 1
                self.dropped_total += 1
            self._queue.append((msg.topic, text))
        self._wake.set()

    def control(self, obj: dict[str, Any]) -> None:
        """Queue a control message (sent before any data)."""
        if not self._closed:
            self._control.append(encode_json(obj).decode())
            self._wake.set()

    def close(self, code: int) -> None:
        """Ask the connection to close with ``code`` (the endpoint does the closing)."""
        if self.close_code is None:
            self.close_code = code
            if self.on_close is not None:
                self.on_close(code)
        self._closed = True
        self._wake.set()

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def pending(self) -> int:
        return len(self._queue) + len(self._control) + (self._state is not None)

    # -- consumer ---------------------------------------------------------------------

    def _next(self) -> str | None:
        if self._control:
            return self._control.popleft()
        if self._dropped:
            counts, self._dropped = self._dropped, {}
            msg = {"type": "dropped", "counts": counts, "total": self.dropped_total}
            return encode_json(msg).decode()
        if self._queue:
            return self._queue.popleft()[1]
        if self._state is not None:
            text, self._state = self._state, None
            return text
        return None

    async def run(self) -> None:
        """Send until closed; returns when closed (the caller closes the socket)."""
        while not self._closed:
            await self._wake.wait()
            self._wake.clear()
            while not self._closed:
                text = self._next()
                if text is None:
                    break
                await self._send(text)
                self.sent += 1

    async def drain_and_stop(self, timeout_s: float) -> None:
        """Send what is queued (bounded by ``timeout_s``), e.g. a last error."""
        with contextlib.suppress(Exception, asyncio.TimeoutError):
            async with asyncio.timeout(timeout_s):
                while (text := self._next()) is not None:
                    await self._send(text)
