"""Creating, reopening and closing sessions (runs on the caller's thread, never the loop).

Reopening restores what the runner needs from the store: the protocol as stored,
the plan steps done (``step_done`` minus later ``step_reopened`` events), the
normaliser (last ``calibration_done``), the trained models (last per method), the
trials already finished (success or timeout) and the blocks already started. The
store's ``recover()`` first closes an interrupted trial (outcome "interrupted"), so
a killed session resumes at that trial (it is run again as a new attempt).
"""

from __future__ import annotations

import contextlib
import re
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from server.features import Normalizer
from server.protocol import Protocol, load_protocol
from server.runtime._faults import FaultLog
from server.runtime._runner import RunnerDeps, SessionRunner
from server.runtime._session import LiveSession, Publish
from server.runtime._streams import session_streams
from server.storage import DataRoot, SessionExistsError
from server.task import make_plan

_PROTOCOL_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}\.toml")
RESUME_GAP_S = 1.0  # session time skipped over a restart, so timestamps stay increasing


def protocol_path(protocols_dir: Path, name: str) -> Path:
    """``protocols_dir/name`` for a plain file name (no path may leave the folder)."""
    if not _PROTOCOL_RE.fullmatch(name):
        raise ValueError(f"protocol: {name!r} is not a protocol file name (NAME.toml)")
    path = (protocols_dir / name).resolve()
    if path.parent != protocols_dir.resolve():
        raise ValueError(f"protocol: {name!r} is not in {protocols_dir}")
    return path


def new_session_id(root: DataRoot, participant_code: str, now: datetime | None = None) -> str:
    stamp = (now or datetime.now(UTC)).strftime("%Y%m%d-%H%M%S")
    base = f"{participant_code}-{stamp}"
    sid, n = base, 1
    while (root.path / sid).exists():
        n += 1
        sid = f"{base}-{n}"
    return sid


def create_session(
    root: DataRoot,
    protocols_dir: Path,
    participant_code: str,
    protocol_name: str,
    *,
    clock_t0_s: float,
    publish: Publish,
    faults: FaultLog,
    deps: RunnerDeps,
    runtime_meta: dict[str, Any],
) -> SessionRunner:
    """Create a session folder (registering the pseudonymous code if new) and its runner."""
    protocol = load_protocol(protocol_path(protocols_dir, protocol_name))
    if participant_code not in root.participants():
        root.add_participant(participant_code)
    n_ch, fs = protocol.emg.n_channels, protocol.emg.fs_hz
    for _ in range(5):
        sid = new_session_id(root, participant_code)
        try:
            store = root.create_session(
                sid,
                participant_code,
                streams=session_streams(n_ch, fs),
                meta={
                    "protocol_file": protocol_name,
                    "emg_channels": n_ch,
                    "emg_fs_hz": fs,
                    "clock_origin_utc": datetime.now(UTC).isoformat(),
                    "runtime": runtime_meta,
                },
            )
            break
        except SessionExistsError:
            continue
    else:
        raise OSError(f"could not find a free session id for {participant_code}")
    writer = store.writer(records_wake=deps.records_wake, mode=deps.write_mode)
    writer.set_protocol(protocol.resolved())
    plan = make_plan(protocol)
    session = LiveSession(
        store, writer, protocol, plan,
        clock_t0_s=clock_t0_s, t_offset_s=0.0, publish=publish, faults=faults, n_channels=n_ch,
        flush_s=deps.flush_s,
    )  # fmt: skip
    session.emit("session_created", 0.0, {"protocol": protocol.name, "plan": plan.to_records()})
    return SessionRunner(session, deps)


def open_session(
    root: DataRoot,
    session_id: str,
    *,
    clock_t0_s: float,
    publish: Publish,
    faults: FaultLog,
    deps: RunnerDeps,
) -> SessionRunner:
    """Reopen a session (after a restart or a crash) and restore the runner's state."""
    store = root.open_session(session_id)
    rp = store.recover()
    stored = store.protocol()
    if stored is None:
        raise ValueError(f"session {session_id}: no protocol stored")
    protocol = Protocol.model_validate(stored)
    plan = make_plan(protocol)
    n_ch = len(store.streams["emg"].names) if "emg" in store.streams else protocol.emg.n_channels
    writer = store.writer(records_wake=deps.records_wake, mode=deps.write_mode)
    t_offset = (rp.last_sample_t_s or 0.0) + RESUME_GAP_S
    events = store.events()
    if events:
        t_offset = max(t_offset, max((e.t_s or 0.0) for e in events) + RESUME_GAP_S)
    session = LiveSession(
        store, writer, protocol, plan,
        clock_t0_s=clock_t0_s, t_offset_s=t_offset, publish=publish, faults=faults,
        n_channels=n_ch, flush_s=deps.flush_s,
    )  # fmt: skip
    session.resume_point = rp
    runner = SessionRunner(session, deps)
    _restore(runner, events)
    session.emit(
        "session_resumed",
        t_offset,
        {
            "resume_block_index": rp.block_index,
            "resume_trial_index": rp.trial_index,
            "clean_shutdown": rp.clean_shutdown,
            "interrupted_trials": [[t.block_index, t.trial_index] for t in rp.interrupted],
        },
    )
    runner.finished = runner.next_step() is None
    return runner


def _restore(runner: SessionRunner, events: list[Any]) -> None:
    s, store = runner.session, runner.session.store
    for ev in events:
        payload = ev.payload if isinstance(ev.payload, dict) else {}
        if ev.kind == "step_done" and "step_index" in payload:
            s.steps_done.add(int(payload["step_index"]))
        elif ev.kind == "step_reopened" and "step_index" in payload:
            s.steps_done.discard(int(payload["step_index"]))
        elif ev.kind == "calibration_done" and "normalizer" in payload:
            s.normalizer = Normalizer.model_validate(payload["normalizer"])
    for m in store.models():
        s.models[m.kind] = m.parameters
        tau = (
            m.parameters.get("training_max_abs_tau_f_nm")
            if isinstance(m.parameters, dict)
            else None
        )
        if isinstance(tau, int | float) and tau > 0:
            s.tau_f_max_nm[m.kind] = float(tau)
    for t in store.trials():
        if t.outcome in ("success", "timeout"):
            runner.trials_done.add((t.block_index, t.trial_index))
    for b in store.blocks():
        runner.blocks_started.add(b.block_index)


def close_session(runner: SessionRunner) -> None:
    """Flush the row buffers, stop the source and close the writer (commits everything)."""
    s = runner.session
    try:
        s.flush_rows()
    finally:
        fe = s.frontend
        s.frontend = None
        if fe is not None:
            with contextlib.suppress(Exception):  # a failing device must not block closing
                fe.stop()
        s.writer.close()
