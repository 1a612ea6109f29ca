"""Publish pump: decouples the loop thread from the publisher.

The loop calls ``offer(topic, payload)``, which only takes a lock for a few
microseconds and never waits. A dedicated thread hands the items to the
``Publisher``. What is guaranteed:

- ``"state"`` frames go through a *latest-value slot*: a slow publisher receives
  the newest frame when it is ready again; older frames are dropped (counted).
- Other topics (``events``, ``progress``, ``session``) go through a bounded FIFO
  (default 10 000 items); when it is full the *oldest* item is dropped (counted).
  Nothing is lost from the record: events are also written to storage.
- An exception raised by the publisher is counted and logged (once per second at
  most); the pump keeps going.
- A publisher stuck forever blocks only the pump thread; the loop keeps its
  deadlines and storage keeps receiving every sample.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from typing import Generic, Protocol, TypeVar

_log = logging.getLogger(__name__)


T = TypeVar("T")
T_contra = TypeVar("T_contra", contravariant=True)


class Sink(Protocol[T_contra]):
    """Where a pump delivers: a ``Publisher`` (payloads) or the scene adapter (poses)."""

    def publish(self, topic: str, payload: T_contra) -> None: ...


class PublishPump(Generic[T]):
    """Non-blocking hand-off from the loop to a ``Publisher`` (see module docstring).

    ``synchronous=True`` makes ``offer`` call the publisher directly (tests on a fake
    clock that want deterministic delivery; never use it with a real loop).
    """

    def __init__(
        self, publisher: Sink[T], max_queue: int = 10_000, synchronous: bool = False
    ) -> None:
        self._publisher = publisher
        self._sync = synchronous
        self._cond = threading.Condition(threading.Lock())
        self._latest: T | None = None
        self._queue: deque[tuple[str, T]] = deque()
        self._max_queue = int(max_queue)
        self._stop = False
        self._thread: threading.Thread | None = None
        self.state_dropped = 0
        self.events_dropped = 0
        self.errors = 0
        self.delivered = 0
        self._last_err_log = -1e9

    def offer(self, topic: str, payload: T) -> None:
        """Hand ``payload`` on ``topic`` to the pump; never blocks on the publisher."""
        if self._sync:
            self._deliver(topic, payload)
            return
        with self._cond:
            if topic == "state":
                if self._latest is not None:
                    self.state_dropped += 1
                self._latest = payload
            else:
                if len(self._queue) >= self._max_queue:
                    self._queue.popleft()
                    self.events_dropped += 1
                self._queue.append((topic, payload))
            self._cond.notify()

    def start(self) -> None:
        if self._sync or (self._thread is not None and self._thread.is_alive()):
            return
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="impedance-publish", daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 1.0) -> None:
        """Stop the pump thread; a publisher stuck forever is abandoned (daemon thread)."""
        with self._cond:
            self._stop = True
            self._cond.notify()
        if self._thread is not None:
            self._thread.join(timeout_s)
        self._thread = None

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._stop and self._latest is None and not self._queue:
                    self._cond.wait()
                if self._stop:
                    return
                # Events first: they are ordered and rarer; then the newest frame.
                if self._queue:
                    topic, payload = self._queue.popleft()
                elif self._latest is not None:
                    topic, payload = "state", self._latest
                    self._latest = None
                else:
                    continue
            self._deliver(topic, payload)

    def _deliver(self, topic: str, payload: T) -> None:
        try:
            self._publisher.publish(topic, payload)
            self.delivered += 1
        except Exception:
            self.errors += 1
            now = time.monotonic()
            if now - self._last_err_log > 1.0:
                self._last_err_log = now
                _log.exception("publisher raised on topic %r (%d errors)", topic, self.errors)

    def counters(self) -> dict[str, int]:
        return {
            "delivered": self.delivered,
            "state_dropped": self.state_dropped,
            "events_dropped": self.events_dropped,
            "errors": self.errors,
        }
