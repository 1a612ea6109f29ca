"""Login rate limit: exponential backoff per (user name, client address) and per address.

The first ``free_failures`` failures of a (user, address) cost nothing; each
further failure doubles the wait before the next attempt is even checked (1 s,
2 s, 4 s, ... up to ``max_backoff_s``). A success clears the key. The client
address has a key of its own (``address_free_failures``, forgotten
``address_window_s`` after its last failure), so a flood of different user names
from one address is limited too.

An attempt is charged *before* its password is checked (``reserve``): the slow
argon2 verification runs after the charge, so concurrent guesses cannot all pass
the check before any of them is counted. A success gives the charge back.

State is in memory: a restart resets it, which an attacker cannot trigger remotely.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

_MAX_KEYS = 10_000


@dataclass(slots=True)
class _Entry:
    failures: int
    locked_until_s: float


class LoginRateLimiter:
    """Counts failed logins; ``clock`` returns monotonic seconds (injectable for tests)."""

    def __init__(
        self,
        free_failures: int = 5,
        max_backoff_s: float = 900.0,
        clock: Callable[[], float] = time.monotonic,
        *,
        address_free_failures: int = 20,
        address_window_s: float = 3600.0,
    ) -> None:
        self.free_failures = int(free_failures)
        self.max_backoff_s = float(max_backoff_s)
        self.address_free_failures = int(address_free_failures)
        self.address_window_s = float(address_window_s)
        self.clock = clock
        self._lock = threading.Lock()
        self._entries: dict[tuple[str, str], _Entry] = {}
        self._addresses: dict[str, _Entry] = {}
        self._address_last_s: dict[str, float] = {}

    def retry_after_s(self, user: str, address: str) -> float:
        """Seconds to wait before this (user, address) may try again; 0 if allowed now."""
        with self._lock:
            return self._wait_locked(user.lower(), address, self.clock())

    def _wait_locked(self, user: str, address: str, now: float) -> float:
        e = self._entries.get((user, address))
        a = self._address_entry(address, now)
        wait = 0.0 if e is None else e.locked_until_s - now
        if a is not None:
            wait = max(wait, a.locked_until_s - now)
        return max(0.0, wait)

    def _address_entry(self, address: str, now: float) -> _Entry | None:
        last = self._address_last_s.get(address)
        if last is not None and now - last > self.address_window_s:
            self._addresses.pop(address, None)
            self._address_last_s.pop(address, None)
        return self._addresses.get(address)

    def reserve(self, user: str, address: str) -> float:
        """Charge one attempt before its password is checked.

        Returns 0 if the attempt may go on (it now counts as a failure until
        ``success``), else the seconds to wait (nothing charged).
        """
        user = user.lower()
        now = self.clock()
        with self._lock:
            wait = self._wait_locked(user, address, now)
            if wait > 0:
                return wait
            self._charge_locked(user, address, now)
            return 0.0

    def failure(self, user: str, address: str) -> float:
        """Record a failure (not reserved before); returns the backoff now in force [s]."""
        with self._lock:
            return self._charge_locked(user.lower(), address, self.clock())

    def _charge_locked(self, user: str, address: str, now: float) -> float:
        key = (user, address)
        if len(self._entries) >= _MAX_KEYS and key not in self._entries:
            # Forget unlocked entries first, so a flood of names cannot grow memory.
            self._entries = {k: v for k, v in self._entries.items() if v.locked_until_s > now}
        if len(self._addresses) >= _MAX_KEYS and address not in self._addresses:
            self._addresses = {k: v for k, v in self._addresses.items() if v.locked_until_s > now}
            self._address_last_s = {k: self._address_last_s[k] for k in self._addresses}
        e = self._entries.setdefault(key, _Entry(0, 0.0))
        backoff = self._bump(e, self.free_failures, now)
        a = self._address_entry(address, now)
        if a is None:
            a = self._addresses[address] = _Entry(0, 0.0)
        self._address_last_s[address] = now
        return max(backoff, self._bump(a, self.address_free_failures, now))

    def _bump(self, e: _Entry, free: int, now: float) -> float:
        e.failures += 1
        excess = e.failures - free
        backoff = 0.0 if excess < 0 else min(2.0**excess, self.max_backoff_s)
        e.locked_until_s = max(e.locked_until_s, now + backoff)
        return backoff

    def success(self, user: str, address: str) -> None:
        """A correct password: clear the (user, address) key, give the address its charge back."""
        with self._lock:
            self._entries.pop((user.lower(), address), None)
            a = self._addresses.get(address)
            if a is not None and a.failures > 0:
                a.failures -= 1
                if a.failures < self.address_free_failures:
                    a.locked_until_s = 0.0  # below the threshold nothing is in force
