"""A bounded pool for password checks: argon2 on its own few threads, never queued.

argon2id costs ``argon2_memory_kib`` (64 MiB by default) and tens of milliseconds
per check. Run in the thread pool that also serves the sync routes, a flood of
logins with made-up names filled that pool and the memory (ten at once took the
process from ~450 MiB to ~1.1 GiB and the dashboard's requests from ~130 ms to
~1.5 s). Here at most ``max_concurrent`` checks run at once, on threads of their
own; a login that finds every slot taken is refused at once (the route answers
503 with ``Retry-After``) instead of waiting in a queue that would grow with the
attack.
"""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

T = TypeVar("T")

THREAD_PREFIX = "argon2"


class PasswordCheckPool:
    """``try_acquire`` a slot, then either ``await run_and_release(fn)`` or ``release``."""

    def __init__(self, max_concurrent: int) -> None:
        if max_concurrent < 1:
            raise ValueError(f"max_concurrent: must be >= 1, got {max_concurrent}")
        self.max_concurrent = int(max_concurrent)
        self._slots = threading.BoundedSemaphore(self.max_concurrent)
        self._executor = ThreadPoolExecutor(self.max_concurrent, thread_name_prefix=THREAD_PREFIX)
        self.refused = 0  # logins turned away because every slot was taken

    def try_acquire(self) -> bool:
        """Take a slot without waiting; False (and counted) if all are taken."""
        if self._slots.acquire(blocking=False):
            return True
        self.refused += 1
        return False

    def release(self) -> None:
        self._slots.release()

    async def run_and_release(self, fn: Callable[[], T]) -> T:
        """Run ``fn`` on the pool's own threads in the slot the caller holds, and free
        the slot when ``fn`` returns. The slot is freed by the worker, not by the
        awaiting request: a client that disconnects mid-check cannot free a slot
        whose argon2 is still running."""

        def job() -> T:
            try:
                return fn()
            finally:
                self._slots.release()

        try:
            future = self._executor.submit(job)
        except BaseException:
            self._slots.release()
            raise
        return await asyncio.wrap_future(future)

    def close(self) -> None:
        self._executor.shutdown(wait=False, cancel_futures=True)
