"""``CommandReplies``: a command resent under the same idempotency key runs once.

The defect it mends: a page's socket closed between its command and the answer (the
browser suite's socket drops do this on purpose; CI once lost a "start calibration"
that way), so the command was either lost with the closing connection or, had the page
sent it again, run twice.
"""

from __future__ import annotations

import asyncio

import pytest

from server.api._replies import CommandReplies

SCOPE = ("clinician", "cookie-key-1")


class Counted:
    """A command whose runs are counted; it waits for ``gate`` when one is given."""

    def __init__(self, gate: asyncio.Event | None = None) -> None:
        self.runs = 0
        self.gate = gate
        self.started = asyncio.Event()

    async def __call__(self) -> dict:
        self.runs += 1
        self.started.set()
        if self.gate is not None:
            await self.gate.wait()
        return {"ok": True, "message": f"run {self.runs}"}


def test_a_key_seen_before_answers_without_running_again() -> None:
    async def main() -> None:
        r, cmd = CommandReplies(), Counted()
        first = await r.run(SCOPE, "k" * 16, cmd)
        second = await r.run(SCOPE, "k" * 16, cmd)
        assert cmd.runs == 1
        assert first == second == {"ok": True, "message": "run 1"}
        assert r.replayed == 1
        await r.run(SCOPE, "j" * 16, cmd)  # another key runs
        assert cmd.runs == 2

    asyncio.run(main())


def test_a_copy_arriving_while_the_command_runs_waits_for_it() -> None:
    async def main() -> None:
        gate = asyncio.Event()
        r, cmd = CommandReplies(), Counted(gate)
        a = asyncio.ensure_future(r.run(SCOPE, "k" * 16, cmd))
        await cmd.started.wait()
        b = asyncio.ensure_future(r.run(SCOPE, "k" * 16, cmd))
        await asyncio.sleep(0)  # let b reach its wait (an event-loop turn, not a timing margin)
        gate.set()
        assert await a == await b == {"ok": True, "message": "run 1"}
        assert cmd.runs == 1

    asyncio.run(main())


def test_a_cancelled_caller_leaves_the_command_running_and_its_answer_stored() -> None:
    """The socket that sent the command closes mid-command (its receive loop is
    cancelled): the command completes, and the copy the page sends after reconnecting
    gets its answer."""

    async def main() -> None:
        gate = asyncio.Event()
        r, cmd = CommandReplies(), Counted(gate)
        caller = asyncio.ensure_future(r.run(SCOPE, "k" * 16, cmd))
        await cmd.started.wait()
        caller.cancel()
        with pytest.raises(asyncio.CancelledError):
            await caller
        gate.set()
        assert await r.run(SCOPE, "k" * 16, cmd) == {"ok": True, "message": "run 1"}
        assert cmd.runs == 1

    asyncio.run(main())


def test_keys_are_scoped_by_credential() -> None:
    async def main() -> None:
        r, cmd = CommandReplies(), Counted()
        await r.run(("clinician", "cookie-a"), "k" * 16, cmd)
        await r.run(("clinician", "cookie-b"), "k" * 16, cmd)
        await r.run(("participant", "cookie-a"), "k" * 16, cmd)
        assert cmd.runs == 3

    asyncio.run(main())


def test_a_failed_command_is_not_stored() -> None:
    async def main() -> None:
        r = CommandReplies()
        calls = []

        async def failing() -> dict:
            calls.append(1)
            raise RuntimeError("engine down")

        with pytest.raises(RuntimeError, match="engine down"):
            await r.run(SCOPE, "k" * 16, failing)
        with pytest.raises(RuntimeError, match="engine down"):
            await r.run(SCOPE, "k" * 16, failing)
        assert len(calls) == 2 and len(r) == 0

    asyncio.run(main())


def test_the_store_is_bounded_and_answers_expire() -> None:
    now = [0.0]

    async def main() -> None:
        r, cmd = CommandReplies(max_entries=3, ttl_s=10.0, clock=lambda: now[0]), Counted()
        for i in range(5):
            await r.run(SCOPE, f"key-{i:012d}", cmd)
        assert len(r) == 3
        await r.run(SCOPE, f"key-{0:012d}", cmd)  # evicted (oldest): runs again
        assert cmd.runs == 6
        now[0] = 10.5  # every answer is now older than ttl_s
        await r.run(SCOPE, f"key-{4:012d}", cmd)
        assert cmd.runs == 7 and len(r) == 1

    asyncio.run(main())
