"""Each client's recent command answers, by the command's idempotency key.

A page's websocket can close between its ``command`` and the answer: a server restart,
a network change, the ping timeout. The page cannot tell whether the command ran, so it
sends the same message again once it has reconnected (``web/static/js/ws.js``). The key
it carries (``CommandMsg.idempotency_key``, random per page load) makes that safe:

- a key seen before answers with the stored answer, and the command does not run again;
- a key whose command is still running (in the engine's thread pool) waits for it;
- the command itself runs as a task of its own, shielded from the connection that sent
  it, so a socket closing mid-command neither cancels it nor loses its answer.

Keys are scoped by the client's credential (role and cookie or link token): one client
cannot read or replay another's answers. The store is bounded (``max_entries``, oldest
first) and answers expire after ``ttl_s``.
"""

from __future__ import annotations

import asyncio
import time
from collections import OrderedDict
from collections.abc import Awaitable, Callable
from typing import Any

__all__ = ["CommandReplies"]

Answer = dict[str, Any]
Scope = tuple[str, str]  # (role, credential key)


class CommandReplies:
    """Answers by (scope, key); commands in flight by the same."""

    def __init__(
        self,
        max_entries: int = 1024,
        ttl_s: float = 600.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.max_entries = int(max_entries)
        self.ttl_s = float(ttl_s)
        self._clock = clock
        self._done: OrderedDict[tuple[str, str, str], tuple[float, Answer]] = OrderedDict()
        self._running: dict[tuple[str, str, str], asyncio.Task[Answer]] = {}
        self.replayed = 0  # answers given from the store or a running twin

    def __len__(self) -> int:
        return len(self._done)

    async def run(self, scope: Scope, key: str, command: Callable[[], Awaitable[Answer]]) -> Answer:
        """``command()``'s answer, running it only if ``key`` is new in ``scope``.

        An exception from ``command`` reaches every caller waiting on it and is not
        stored: the key may be tried again.
        """
        k = (scope[0], scope[1], key)
        self._expire()
        stored = self._done.get(k)
        if stored is not None:
            self.replayed += 1
            return stored[1]
        task = self._running.get(k)
        if task is not None:
            self.replayed += 1
        else:
            task = asyncio.ensure_future(command())
            self._running[k] = task
            task.add_done_callback(lambda t: self._finished(k, t))
        # shield: a caller cancelled with its socket leaves the command running
        return await asyncio.shield(task)

    def _finished(self, k: tuple[str, str, str], task: asyncio.Task[Answer]) -> None:
        self._running.pop(k, None)
        if task.cancelled() or task.exception() is not None:
            return
        self._done[k] = (self._clock(), task.result())
        self._done.move_to_end(k)
        while len(self._done) > self.max_entries:
            self._done.popitem(last=False)

    def _expire(self) -> None:
        limit = self._clock() - self.ttl_s
        while self._done:
            k, (t, _) = next(iter(self._done.items()))
            if t >= limit:
                return
            del self._done[k]
