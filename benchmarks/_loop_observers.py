"""Websocket observers of ``bench loop``, in a separate process (as browsers would be:
their decoding does not share the server's GIL).

    python benchmarks/_loop_observers.py SPEC_JSON

prints ``{"connected": true}`` once every client is started, then one JSON line with
the latencies and frame counts (or ``{"error": ...}``).
"""

from __future__ import annotations

import asyncio
import json
import os
import sys
import time
from typing import Any


def _observer_client(spec: dict[str, Any]) -> dict[str, Any]:
    """Connect one client per URL; clients ``i < stuck`` never read. Runs in its own
    process (``python _loop_observers.py SPEC_JSON``)."""
    import websockets

    urls, origin, stuck, seconds = spec["urls"], spec["origin"], spec["stuck"], spec["seconds"]
    lat: list[float] = []
    frames = [0] * len(urls)

    async def reader(i: int, url: str, stop: asyncio.Event) -> None:
        async with websockets.connect(url, origin=origin, max_queue=1 if i < stuck else 64) as ws:
            if i < stuck:
                await stop.wait()  # connected, never reads: its socket fills up
                return
            while not stop.is_set():
                try:
                    text = await asyncio.wait_for(ws.recv(), timeout=0.5)
                except TimeoutError:
                    continue
                now = time.perf_counter()
                msg = json.loads(text)
                if msg.get("type") == "ping":  # the server's liveness check
                    await ws.send(json.dumps({"type": "pong", "id": msg.get("id")}))
                elif msg.get("type") == "state":
                    frames[i] += 1
                    arrival = msg.get("data", {}).get("arrival_t_s")
                    if arrival is not None and now >= spec["measure_from"]:
                        lat.append(now - arrival)

    async def run() -> list[Any]:
        stop = asyncio.Event()
        tasks = [asyncio.create_task(reader(i, u, stop)) for i, u in enumerate(urls)]
        print(json.dumps({"connected": True}), flush=True)
        await asyncio.sleep(seconds)
        stop.set()
        res = await asyncio.gather(*tasks, return_exceptions=True)
        # A stuck client is closed by the server's ping timeout (as it should be).
        errors = [repr(r) for r in res[stuck:] if isinstance(r, BaseException)]
        if errors:
            raise RuntimeError(errors[0])
        return res

    res = asyncio.run(run())
    closed = [isinstance(r, BaseException) for r in res[:stuck]]
    return {"latencies": lat, "frames": frames, "stuck_closed": closed}


def client_main(spec_json: str) -> int:
    """Run the observers of ``spec_json``; their result (or error) as one JSON line."""
    # Browsers are not pinned: undo the CPU pinning inherited from the server's process.
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, range(os.cpu_count() or 1))
    try:
        print(json.dumps(_observer_client(json.loads(spec_json))), flush=True)
    except Exception as exc:
        print(json.dumps({"error": f"{type(exc).__name__}: {exc}"}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(client_main(sys.argv[1]))
