"""One measured run of ``bench loop``: up to the publisher, or through the web app to
websocket observers in a separate process."""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from _loop_engine import WARMUP_S, build_engine

OBSERVERS = Path(__file__).resolve().parent / "_loop_observers.py"


# ----- publisher-only mode ------------------------------------------------------------


class LatencyPublisher:
    """Records, for every state frame, publish time - EMG arrival time."""

    def __init__(self) -> None:
        self.latencies: list[float] = []
        self.frames = 0

    def publish(self, topic: str, payload: dict) -> None:
        if topic == "state":
            self.frames += 1
            arrival = payload.get("arrival_t_s")
            if arrival is not None:
                self.latencies.append(time.perf_counter() - arrival)


# ----- runs ---------------------------------------------------------------------------


def _placement(child: bool, pin: str) -> list[int] | None:
    """Returns the engine process's CPUs (``pin`` "engine" or "both": the last CPU) and
    pins this process, the web server's side, to the others for "both"; otherwise
    (inline, or "none") nothing is pinned."""
    import os

    from server.api import cpu_plan, pin_this_process

    everything = list(range(os.cpu_count() or 1))
    plan = cpu_plan(everything) if child and pin in ("engine", "both") else None
    pin_this_process(plan[1] if plan is not None and pin == "both" else everything)
    return None if plan is None else plan[0]


def run_publisher_only(
    seconds: float, tick_hz: float, rt: int | None, child: bool, pin: str = "engine"
) -> dict[str, Any]:
    pub = LatencyPublisher()
    with tempfile.TemporaryDirectory() as tmp:
        cpus = _placement(child, pin)
        engine, ops = build_engine(Path(tmp) / "data", pub, tick_hz, rt, child, cpus)
        engine.start()
        try:
            ops.start_block()
            time.sleep(WARMUP_S)
            ops.reset()
            pub.latencies.clear()
            pub.frames = 0
            time.sleep(seconds)
            out = ops.summary()
        finally:
            engine.stop()
    lat = np.asarray(pub.latencies)
    out.update(observers=0, where="publisher", latency=lat, frames=[pub.frames], span_s=seconds)
    out.update(engine="process" if child else "inline", engine_cpus=cpus)
    return out


def run_websockets(
    seconds: float,
    n_obs: int,
    stuck: int,
    tick_hz: float,
    rt: int | None,
    child: bool,
    pin: str = "engine",
) -> dict[str, Any]:
    import uvicorn

    from server.api import create_app
    from server.api._settings import Settings

    with tempfile.TemporaryDirectory() as tmp:
        data_dir = Path(tmp) / "data"
        settings = Settings(
            data_dir=data_dir, port=0, viser_enabled=False, ws_max_clients=max(64, n_obs + 4)
        )
        from server.api._hub import Hub

        hub = Hub()
        cpus = _placement(child, pin)
        engine, ops = build_engine(data_dir, hub, tick_hz, rt, child, cpus)
        app = create_app(settings, engine=engine, hub=hub)
        server = uvicorn.Server(
            uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning", lifespan="on")
        )
        th = threading.Thread(target=server.run, name="uvicorn", daemon=True)
        th.start()
        t_wait = time.monotonic()
        while not server.started:
            # the lifespan starts the engine process (spawn + imports: slow on a loaded machine)
            if time.monotonic() - t_wait > 150 or not th.is_alive():
                raise RuntimeError("uvicorn did not start")
            time.sleep(0.05)
        port = server.servers[0].sockets[0].getsockname()[1]
        try:
            ops.start_block()
            links = app.state.services.links
            urls = [
                f"ws://127.0.0.1:{port}/ws/observer/{links.create('observer', None).token}"
                for _ in range(n_obs)
            ]
            spec = {
                "urls": urls,
                "origin": f"http://127.0.0.1:{port}",
                "stuck": stuck,
                "seconds": WARMUP_S + seconds,
                "measure_from": time.perf_counter() + WARMUP_S + 2.0,
            }
            proc = subprocess.Popen(
                [sys.executable, str(OBSERVERS), json.dumps(spec)],
                stdout=subprocess.PIPE,
                text=True,
            )
            assert proc.stdout is not None
            first = json.loads(proc.stdout.readline() or '{"error": "observers did not start"}')
            if "error" in first:
                raise RuntimeError(first["error"])
            time.sleep(WARMUP_S)
            ops.reset()
            time.sleep(seconds)
            out = ops.summary()
            res = json.loads(proc.stdout.readline() or '{"error": "no result from observers"}')
            proc.wait(30)
            if "error" in res:
                raise RuntimeError(res["error"])
            out["hub"] = {
                k: getattr(hub, k)
                for k in ("published", "state_coalesced", "pending_dropped")
                if hasattr(hub, k)
            }
        finally:
            server.should_exit = True
            th.join(30)
    out.update(
        engine="process" if child else "inline",
        engine_cpus=cpus,
        observers=n_obs,
        stuck=stuck,
        where="websocket",
        latency=np.asarray(res["latencies"]),
        frames=res["frames"],
        stuck_closed=res.get("stuck_closed", []),
    )
    return out
