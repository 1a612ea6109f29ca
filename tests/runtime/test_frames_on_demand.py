"""State frames on demand (``Ticker.frames_on_demand``, the headless engine's mode).

A frame only reads the state, so an engine that builds none per frame period stores
the same session; a snapshot still gets the current frame.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from server.runtime import Role
from server.runtime._ticker import Ticker
from server.storage import DataRoot
from tests.runtime.conftest import Rig


def _block(rig: Rig, seconds: float) -> str:
    rig.quick_blocks()
    rig.cmd(type="start_block", index=0)
    rig.cmd(type="ready", role=Role.PARTICIPANT)
    rig.run(seconds)
    session_id: str = rig.runner.session.session_id
    rig.engine.stop()
    return session_id


def _streams(rig: Rig, session_id: str) -> dict[str, bytes]:
    store = DataRoot(rig.engine.data_root.path).open_session(session_id)
    out = {}
    for name in sorted(store.streams):
        t_s, cols = store.read_stream(name)
        out[name] = t_s.tobytes() + b"".join(cols[k].tobytes() for k in sorted(cols))
    return out


def test_building_frames_changes_nothing_stored(tmp_path: Path) -> None:
    """The premise of frames on demand: a rig that also builds a frame after every
    tick (60 times more than it publishes) stores the same streams bit for bit."""
    plain = Rig(tmp_path / "plain")
    busy = Rig(tmp_path / "busy")
    ticker = busy.engine.ticker
    tick = ticker.tick
    built: list[float] = []

    def tick_and_frame(runner: Any, info: Any) -> None:
        tick(runner, info)
        built.append(ticker.frame(runner, runner.session.t_sim_s).t_s)

    ticker.tick = tick_and_frame  # type: ignore[method-assign]
    a, b = _streams(plain, _block(plain, 2.0)), _streams(busy, _block(busy, 2.0))
    assert len(built) > 500
    assert set(a) == set(b) and {"state", "emg", "rms"} <= set(a)
    assert a == b


def test_on_demand_publishes_no_frames_and_a_snapshot_builds_the_current_one(
    tmp_path: Path,
) -> None:
    rig = Rig(tmp_path)
    rig.quick_blocks()
    rig.cmd(type="start_block", index=0)
    rig.cmd(type="ready", role=Role.PARTICIPANT)
    rig.run(0.5)  # the scripted hand reads published frames: start with them
    n_frames = len(rig.rec.of("state"))
    assert n_frames > 10
    rig.engine.ticker.frames_on_demand()
    rig.engine.run_for(1.0)
    assert len(rig.rec.of("state")) == n_frames  # none published since
    s = rig.runner.session
    seq = rig.engine.ticker.seq
    snap = rig.engine.snapshot()
    state = snap["state"]
    assert state["t_s"] == s.t_sim_s  # the last simulated step, not the last frame slot
    assert state["seq"] == seq + 1
    assert state["phase"] == "block"
    assert state["q_f_deg"] == pytest.approx(np.degrees(rig.runner.activity.sig.q_f_rad))
    rig.engine.stop()


def test_frames_on_demand_is_refused_with_a_scene() -> None:
    ticker = Ticker(
        step_s=1e-3, steps_per_tick=4, max_catchup_ticks=25, publish_hz=60.0,
        scene_hz=30.0, offer_state=lambda topic, frame: None,
        offer_scene=lambda topic, pose: None,
    )  # fmt: skip
    with pytest.raises(ValueError, match="scene"):
        ticker.frames_on_demand()
    assert ticker.on_demand is False
