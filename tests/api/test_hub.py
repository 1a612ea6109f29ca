"""The websockets hub and per-client channels (event-loop side, no sockets).

A channel's ``send`` is an async function of the test, so a "slow client" is one
whose send awaits an event the test controls.
"""

from __future__ import annotations

import asyncio
import json
import threading

import pytest

from server.api import Channel, Hub
from server.api._views import full_view

from ._support import msg


class Recorder:
    """An async send that records frames; ``gate`` cleared = a client that stopped reading."""

    def __init__(self) -> None:
        self.frames: list[dict] = []
        self.gate = asyncio.Event()
        self.gate.set()

    async def send(self, text: str) -> None:
        await self.gate.wait()
        self.frames.append(json.loads(text))


async def _settle(n: int = 5) -> None:
    for _ in range(n):
        await asyncio.sleep(0)


def _channel(rec: Recorder, queue_max: int = 256) -> Channel:
    return Channel(rec.send, full_view(None), role="clinician", queue_max=queue_max)


async def _run_with(hub: Hub, *channels: Channel) -> list[asyncio.Task]:
    hub.attach(asyncio.get_running_loop())
    for ch in channels:
        hub.add(ch)
    return [asyncio.create_task(ch.run()) for ch in channels]


async def _stop(tasks: list[asyncio.Task], *channels: Channel) -> None:
    for ch in channels:
        ch.close(1000)
    await asyncio.wait_for(asyncio.gather(*tasks, return_exceptions=True), 2.0)


def test_sequence_numbers_per_topic() -> None:
    async def main() -> list[dict]:
        hub, rec = Hub(), Recorder()
        ch = _channel(rec)
        tasks = await _run_with(hub, ch)
        for i in range(3):
            hub.publish("events", msg({"kind": "e", "i": i}))
        hub.publish("progress", msg({"kind": "p"}))
        await _settle()
        hub.publish("events", msg({"kind": "e", "i": 3}))
        await _settle()
        await _stop(tasks, ch)
        return rec.frames

    frames = asyncio.run(main())
    events = [(f["seq"], f["data"]["i"]) for f in frames if f["type"] == "events"]
    assert events == [(1, 0), (2, 1), (3, 2), (4, 3)]
    assert [f["seq"] for f in frames if f["type"] == "progress"] == [1]


def test_state_is_a_latest_value_slot() -> None:
    async def main() -> tuple[list[dict], Channel]:
        hub, rec = Hub(), Recorder()
        ch = _channel(rec)
        tasks = await _run_with(hub, ch)
        rec.gate.clear()  # the client stops reading
        for i in range(100):
            hub.publish("state", msg({"i": i}))
            await _settle(1)
        rec.gate.set()
        await _settle(10)
        await _stop(tasks, ch)
        return rec.frames, ch

    frames, ch = asyncio.run(main())
    states = [f["data"]["i"] for f in frames if f["type"] == "state"]
    # One frame was already in flight when reading stopped; afterwards only the newest.
    assert states[-1] == 99
    assert len(states) <= 3
    assert ch.state_skipped >= 96


def test_events_drop_oldest_and_report_the_count() -> None:
    async def main() -> list[dict]:
        hub, rec = Hub(), Recorder()
        ch = _channel(rec, queue_max=10)
        tasks = await _run_with(hub, ch)
        rec.gate.clear()
        for i in range(50):
            hub.publish("events", msg({"i": i}))
        await _settle()
        rec.gate.set()
        await _settle(40)
        await _stop(tasks, ch)
        return rec.frames

    frames = asyncio.run(main())
    kinds = [f["type"] for f in frames]
    dropped = [f for f in frames if f["type"] == "dropped"]
    assert len(dropped) == 1
    received = [f["data"]["i"] for f in frames if f["type"] == "events"]
    # The first item was taken by the blocked send; then the queue kept the newest 10.
    assert received[-10:] == list(range(40, 50))
    assert dropped[0]["counts"] == {"events": 50 - len(received)}
    assert kinds.index("dropped") < kinds.index("events", kinds.index("dropped"))


def test_slow_channel_does_not_delay_another() -> None:
    async def main() -> tuple[list[dict], list[dict]]:
        hub, slow, fast = Hub(), Recorder(), Recorder()
        ch_slow, ch_fast = _channel(slow, queue_max=8), _channel(fast, queue_max=1000)
        tasks = await _run_with(hub, ch_slow, ch_fast)
        slow.gate.clear()  # stuck forever
        for i in range(200):
            hub.publish("events", msg({"i": i}))
            hub.publish("state", msg({"i": i}))
            await _settle(2)
        await _stop(tasks[1:], ch_fast)
        tasks[0].cancel()
        return slow.frames, fast.frames

    slow_frames, fast_frames = asyncio.run(main())
    assert [f["data"]["i"] for f in fast_frames if f["type"] == "events"] == list(range(200))
    assert len(slow_frames) <= 1


def test_publish_from_threads_never_blocks_and_is_bounded() -> None:
    """publish() from 4 threads while the event loop is blocked: never waits, memory bounded."""

    async def main() -> tuple[list[bool], Hub, list[dict]]:
        hub, rec = Hub(pending_max=100), Recorder()
        ch = _channel(rec, queue_max=1000)
        tasks = await _run_with(hub, ch)
        await _settle()

        def worker(k: int) -> None:
            for i in range(2000):
                hub.publish("events", msg({"k": k, "i": i}))
                hub.publish("state", msg({"k": k, "i": i}))

        threads = [threading.Thread(target=worker, args=(k,)) for k in range(4)]
        for t in threads:
            t.start()
        # The event loop is blocked here on purpose, so nothing is drained: a publish that
        # waited on the loop would never return. The join timeout only ends a hang (it is
        # no speed bound), so the test does not depend on the machine's load.
        for t in threads:
            t.join(timeout=120.0)
        finished = [not t.is_alive() for t in threads]
        await _settle(20)
        await _stop(tasks, ch)
        return finished, hub, rec.frames

    finished, hub, frames = asyncio.run(main())
    assert all(finished), "publish() blocked while the event loop could not run"
    assert hub.pending_dropped == 4 * 2000 - 100
    assert len([f for f in frames if f["type"] == "events"]) == 100
    assert hub.published == 2 * 4 * 2000


def test_unknown_topic_and_non_dict_are_dropped() -> None:
    hub = Hub()
    hub.publish("secrets", msg({"x": 1}))
    hub.publish("state", ["not", "a", "dict"])  # type: ignore[arg-type]
    assert hub.unknown_topics == 2 and hub.published == 0


def test_non_finite_values_become_null() -> None:
    async def main() -> list[dict]:
        hub, rec = Hub(), Recorder()
        ch = _channel(rec)
        tasks = await _run_with(hub, ch)
        hub.publish("state", msg({"q": float("nan"), "k": float("inf"), "ok": 1.5}))
        await _settle()
        await _stop(tasks, ch)
        return rec.frames

    (frame,) = asyncio.run(main())
    assert frame["data"] == {"session_id": None, "q": None, "k": None, "ok": 1.5}


@pytest.mark.parametrize("code", [4003, 4000])
def test_close_where_closes_matching_channels(code: int) -> None:
    async def main() -> tuple[Channel, Channel]:
        hub = Hub()
        a = Channel(Recorder().send, full_view(None), role="participant", key="tok-a")
        b = Channel(Recorder().send, full_view(None), role="participant", key="tok-b")
        await _run_with(hub, a, b)
        await asyncio.to_thread(hub.close_where, lambda c: c.key == "tok-a", code)
        await _settle()
        return a, b

    a, b = asyncio.run(main())
    assert a.closed and a.close_code == code
    assert not b.closed
