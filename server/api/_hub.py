"""The websockets hub: the engine's ``Publisher`` and the fan-out to every client.

``publish(topic, payload)`` is called from the engine's threads. It never
blocks: it takes a short ``threading.Lock`` to store the item (latest-value slot
for ``state``, a bounded drop-oldest buffer for the other topics) and, if no
drain is scheduled yet, schedules one on the event loop with
``loop.call_soon_threadsafe``. The drain (event-loop thread) numbers the items
per topic (``seq`` = 1, 2, ...) and offers them to every client's
:class:`Channel`, which never blocks either. So at most one callback per burst
crosses threads, and a slow client delays nobody.

The hub also knows every other live connection of the server: the observers' 3D
relays (``add_relay``), which receive nothing from it but are counted against the
connection caps and closed with the others by ``close_where`` (a revoked link,
a logout). ``last_session_id`` is the session of the newest published frame or
session message: the relays of a link tied to one session stop when another
session's data starts to flow.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
from collections import deque
from collections.abc import Callable
from typing import Protocol

from server.api._admission import Connection
from server.api._channel import Channel, Outbound
from server.runtime.payloads import Payload
from server.runtime.ports import TOPICS

PENDING_MAX = 10_000


class Closable(Connection, Protocol):
    """A live connection (a channel, or a 3D relay): closable by predicate."""

    def close(self, code: int) -> None: ...


class Hub:
    """Publisher port implementation. Attach it to the server's event loop first."""

    def __init__(self, *, pending_max: int = PENDING_MAX) -> None:
        self._lock = threading.Lock()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._scheduled = False
        self._state: Payload | None = None
        self._pending: deque[tuple[str, Payload]] = deque()
        self._pending_max = int(pending_max)
        self._channels: set[Channel] = set()
        self._relays: set[Closable] = set()
        self.last_session_id: str | None = None
        self._seq = dict.fromkeys(TOPICS, 0)
        self.published = 0
        self.pending_dropped = 0
        self.unknown_topics = 0
        self.state_coalesced = 0

    # -- engine side (any thread) --------------------------------------------------------

    def publish(self, topic: str, payload: Payload) -> None:
        """Thread-safe, non-blocking; unknown topics and untyped payloads are counted, dropped."""
        if topic not in self._seq or not isinstance(payload, Payload):
            self.unknown_topics += 1
            return
        sid = getattr(payload, "session_id", None)
        if topic in ("state", "session") and isinstance(sid, str):
            self.last_session_id = sid  # one attribute store: atomic, read lock-free
        with self._lock:
            self.published += 1
            if topic == "state":
                if self._state is not None:
                    self.state_coalesced += 1
                self._state = payload
            else:
                if len(self._pending) >= self._pending_max:
                    self._pending.popleft()
                    self.pending_dropped += 1
                self._pending.append((topic, payload))
            if self._scheduled or self._loop is None:
                return
            self._scheduled = True
            loop = self._loop
        try:
            loop.call_soon_threadsafe(self._drain)
        except RuntimeError:  # loop closed: nobody is listening any more
            with self._lock:
                self._scheduled = False

    # -- event-loop side ----------------------------------------------------------------

    def attach(self, loop: asyncio.AbstractEventLoop) -> None:
        """Deliver on ``loop`` from now on (items published before are delivered too)."""
        with self._lock:
            self._loop = loop
            self._scheduled = True
        loop.call_soon_threadsafe(self._drain)

    def detach(self) -> None:
        with self._lock:
            self._loop = None
            self._scheduled = False
        for ch in list(self._channels):
            ch.close(1001)

    def _drain(self) -> None:
        with self._lock:
            state, self._state = self._state, None
            items = list(self._pending)
            self._pending.clear()
            self._scheduled = False
        channels = tuple(self._channels)
        for topic, payload in items:
            self._fan_out(channels, topic, payload)
        if state is not None:
            self._fan_out(channels, "state", state)

    def _fan_out(self, channels: tuple[Channel, ...], topic: str, payload: Payload) -> None:
        self._seq[topic] += 1
        msg = Outbound(topic, self._seq[topic], payload)
        for ch in channels:
            ch.offer(msg)

    def seqs(self) -> dict[str, int]:
        """The last sequence number of each topic (event-loop thread)."""
        return dict(self._seq)

    def add(self, channel: Channel) -> None:
        self._channels.add(channel)

    def remove(self, channel: Channel) -> None:
        self._channels.discard(channel)

    def add_relay(self, relay: Closable) -> None:
        self._relays.add(relay)

    def remove_relay(self, relay: Closable) -> None:
        self._relays.discard(relay)

    @property
    def channels(self) -> tuple[Channel, ...]:
        return tuple(self._channels)

    def connections(self) -> tuple[Closable, ...]:
        """Every live connection: the channels and the relays (event-loop thread)."""
        return (*self._channels, *self._relays)

    def count(self, role: str | None = None) -> int:
        return sum(1 for c in self.connections() if role is None or c.role == role)

    def close_where(self, predicate: Callable[[Closable], bool], code: int) -> None:
        """Close every client matching ``predicate`` (e.g. a revoked link); any thread."""

        def run() -> None:
            for c in [c for c in self._channels if predicate(c)]:
                c.close(code)
            for r in [r for r in self._relays if predicate(r)]:
                r.close(code)

        loop = self._loop
        if loop is None:
            return
        try:
            running = asyncio.get_running_loop()
        except RuntimeError:
            running = None
        if running is loop:
            run()
        else:
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(run)

    def stats(self) -> dict[str, object]:
        return {
            "clients": {r: self.count(r) for r in ("clinician", "participant", "observer")},
            "relays": len(self._relays),
            "published": self.published,
            "state_coalesced": self.state_coalesced,
            "pending_dropped": self.pending_dropped,
            "client_dropped": sum(c.dropped_total for c in self._channels),
            "client_state_skipped": sum(c.state_skipped for c in self._channels),
            "seq": self.seqs(),
        }
