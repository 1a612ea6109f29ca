"""LiveSession: the open session's store, writer, protocol, plan and live state.

Session time ``t_s`` = loop clock - ``clock_t0_s`` + ``t_offset_s``: 0 at creation;
a reopened session continues after the last stored sample, so session time only
grows across restarts. All writes go through the (batched, off-loop) writer; every
call here is non-blocking. A failing writer is counted as a "storage" fault and never
raises into the loop.
"""

from __future__ import annotations

import math
import operator
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from server.features import Normalizer
from server.protocol import Protocol
from server.runtime._activity import BLANK_SCREEN, Screen
from server.runtime._buffer import RowBuffer
from server.runtime._faults import FaultLog
from server.runtime._streams import CUE_COLUMNS
from server.runtime.payloads import Event, Payload, Progress, make_event, make_progress
from server.storage import SampleBatch, SessionStore, SessionWriter, state_schema
from server.task import ProtocolPlan

FLUSH_S = 0.04  # default hand-off period of buffered samples to the writer [s] (_config)
STATE_NAMES: tuple[str, ...] = state_schema().names

Publish = Callable[[str, Payload], None]


# Fewer finished trials than this are no pattern: no note on their timeouts.
_NOTE_MIN_TRIALS = 3
_TIMEOUT_ADVICE = (
    "the target may be out of reach at this screen scale or the model may not follow"
    " the participant; check the signal and the training result"
)


def timeout_note(n_timeouts: int, n_done: int, n_trials: int) -> str | None:
    """A sentence for the clinician when all or most (more than half) of a block's
    finished trials timed out, else None: a timeout is a failed reach, and a block of
    them usually means the set-up, not the participant, is at fault."""
    if n_done < _NOTE_MIN_TRIALS or 2 * n_timeouts <= n_done:
        return None
    so_far = "" if n_done >= n_trials else " so far"
    if n_timeouts == n_done:
        return f"all {n_done} trials{so_far} timed out: {_TIMEOUT_ADVICE}."
    return f"{n_timeouts} of the {n_done} trials{so_far} timed out: {_TIMEOUT_ADVICE}."


def block_result(rows: Any, n_trials: int) -> dict[str, Any]:
    """SR, TR and NM of a block's finished trials (DESIGN §3.11), with the counts and,
    when all or most of them timed out, a ``note`` in words (see ``timeout_note``)."""
    rows = list(rows)
    ok = [r for r in rows if r[0] == "success"]
    tr = [float(r[1]) for r in ok if r[1] is not None]
    nm = [int(r[2]) for r in rows if r[2] is not None]
    n_timeouts = sum(1 for r in rows if r[0] == "timeout")
    note = timeout_note(n_timeouts, len(rows), n_trials)
    return {
        "trials_done": len(rows),
        "trials_in_block": n_trials,
        "successes": len(ok),
        "timeouts": n_timeouts,
        "success_rate_percent": 100.0 * len(ok) / len(rows) if rows else None,
        "time_to_reach_mean_s": sum(tr) / len(tr) if tr else None,
        "near_misses_mean": sum(nm) / len(nm) if nm else None,
        **({"note": note} if note else {}),
    }


def _last_t(times: list[np.ndarray]) -> float:
    """The latest of the last times of ``times`` [s] (NaN if all are empty): a fault's time."""
    return max((float(t[-1]) for t in times if len(t)), default=math.nan)


def _same_parts(a: list[np.ndarray], b: list[np.ndarray]) -> bool:
    """``a`` and ``b`` hold the very same arrays, in order (identity, not values)."""
    return len(a) == len(b) and all(map(operator.is_, a, b))


def _session_times(times: list[np.ndarray], t0_s: float, offset_s: float) -> np.ndarray:
    """A stream's buffered loop times as one block of session times (``t - t0_s +
    offset_s``, elementwise: the same numbers as part by part)."""
    t = times[0] if len(times) == 1 else np.concatenate(times)
    out: np.ndarray = t - t0_s + offset_s
    return out


def _joined_rows(rows: list[np.ndarray]) -> np.ndarray:
    """A stream's buffered row parts as one float64 block, a copy (a source may reuse
    its arrays)."""
    if len(rows) == 1:
        return np.array(rows[0], dtype=np.float64)
    return np.concatenate(rows, axis=0, dtype=np.float64)


class LiveSession:
    """State of the open session (used on the loop thread under the engine lock)."""

    def __init__(
        self,
        store: SessionStore,
        writer: SessionWriter,
        protocol: Protocol,
        plan: ProtocolPlan,
        *,
        clock_t0_s: float,
        t_offset_s: float,
        publish: Publish,
        faults: FaultLog,
        n_channels: int,
        flush_s: float = FLUSH_S,
    ) -> None:
        self.store = store
        self.writer = writer
        self.protocol = protocol
        self.plan = plan
        self.session_id = store.session_id
        self.participant_code = store.participant_code
        self.clock_t0_s = clock_t0_s
        self.t_offset_s = t_offset_s
        self._publish = publish
        self.faults = faults
        self.n_channels = n_channels
        if not flush_s > 0:
            raise ValueError(f"flush_s: must be > 0, got {flush_s}")
        self.flush_s = float(flush_s)
        self.frontend: Any = None  # EmgFrontEnd once a source is selected
        self.source_kind: str | None = None
        # The source is a virtual participant (it looks at ``screen``): it acknowledges
        # the task and presses Ready itself.
        self.virtual_participant = False
        # the participant's window and scale as its task page last reported them
        self.participant_screen: dict[str, Any] | None = None
        self.normalizer: Normalizer | None = None
        self.models: dict[str, dict[str, Any]] = {}
        self.tau_f_max_nm: dict[str, float] = {}
        self.steps_done: set[int] = set()
        self._last_event_t_s = t_offset_s
        self.recent_events: deque[Event] = deque(maxlen=100)
        # what each finished step produced, for the dashboard's results card (snapshot)
        self.results: dict[str, dict[str, Any]] = {}
        # finished trials per block: trial index -> (outcome, elapsed_s, near_misses)
        self.block_trials: dict[int, dict[int, tuple[str, float | None, int | None]]] = {}
        self.progress: dict[str, Progress] = {}
        self.last_progress: Progress | None = None
        self.resume_point: Any = None
        # Row blocks of full row buffers, waiting for the next hand-off (maybe_flush).
        self._held: list[SampleBatch] = []
        self.state_rows = RowBuffer(STATE_NAMES, self._sink("state"), flush_rows=256)
        self.cue_rows = RowBuffer([c.name for c in CUE_COLUMNS], self._sink("cue"), flush_rows=256)
        # per stream: its parts' loop times and rows, in two lists (joined per hand-off)
        self._chunks: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = {}
        self._next_flush_s = -math.inf
        self.samples_written: dict[str, int] = {}
        self.last_tick_compute_s = 0.0  # previous tick's compute time (state column)
        self.t_sim_s = t_offset_s  # session time of the last simulated 1 ms step
        # What the participant's screen shows (cursor, target, cue, instruction); one
        # immutable tuple replaced each tick, so any thread may read it.
        self.screen: Screen = BLANK_SCREEN

    # ----- time -------------------------------------------------------------------------

    def time(self, t_loop_s: float) -> float:
        """Session time [s] of a loop-clock time."""
        return t_loop_s - self.clock_t0_s + self.t_offset_s

    # ----- samples ----------------------------------------------------------------------

    def _sink(self, stream: str) -> Callable[[np.ndarray, np.ndarray], None]:
        held = self._held  # the list flush_rows empties in place

        def sink(t_s: np.ndarray, rows: np.ndarray) -> None:
            held.append((stream, t_s, rows))

        return sink

    def append_rows(self, batches: list[SampleBatch]) -> None:
        """Queue row blocks ``(stream, t_s (n,), rows (n, columns))`` for storage in one
        writer call (never raises; failures are faults). The arrays are handed over."""
        try:
            ok = self.writer.append_rows(batches)
        except Exception as exc:
            if len(batches) > 1:  # one stream's bad block must not lose the others'
                for batch in batches:
                    self.append_rows([batch])
                return
            self.faults.record("storage", _last_t([batches[0][1]]), str(exc))
            return
        if ok:
            for stream, t_s, _ in batches:
                self.samples_written[stream] = self.samples_written.get(stream, 0) + len(t_s)
        else:
            streams = ", ".join(b[0] for b in batches)
            t_last = _last_t([b[1] for b in batches])
            self.faults.record("storage_queue_full", t_last, f"{streams} batch dropped")

    def _buffer(self, stream: str, t_loop_s: np.ndarray, values: np.ndarray) -> None:
        parts = self._chunks.get(stream)
        if parts is None:
            self._chunks[stream] = ([t_loop_s], [values])
        else:
            parts[0].append(t_loop_s)
            parts[1].append(values)

    def store_raw(self, t_loop_s: np.ndarray, samples: np.ndarray) -> None:
        """Raw EMG as delivered (buffered; handed to the writer every ``flush_s``). The
        loop times are kept and made session times once per hand-off."""
        parts = self._chunks.get("emg")
        if parts is None:
            self._chunks["emg"] = ([t_loop_s], [samples])
        else:
            parts[0].append(t_loop_s)
            parts[1].append(samples)

    def store_features(
        self, t_loop_s: np.ndarray, rows_raw: np.ndarray, rows_norm: np.ndarray | None
    ) -> None:
        if not len(t_loop_s):
            return
        self._buffer("rms", t_loop_s, rows_raw)
        if rows_norm is not None:
            self._buffer("features", t_loop_s, rows_norm)

    def maybe_flush(self, t_s: float) -> None:
        """Hand everything buffered to the writer every ``flush_s`` of session time: one
        batch per stream instead of one per tick (the writer commits every 50 ms, so a
        crash loses at most about flush_s + 50 ms of samples)."""
        if t_s >= self._next_flush_s:
            self._next_flush_s = t_s + self.flush_s
            self.flush_rows()

    def flush_rows(self) -> None:
        """Hand every buffered row and sample to the writer now, in one call: the row
        buffers' blocks and each stream's chunks joined (copies: a source may reuse
        its arrays)."""
        self.state_rows.flush()
        self.cue_rows.flush()
        batches = self._held[:]
        self._held.clear()
        if self._chunks:
            chunks, self._chunks = self._chunks, {}
            t0_s, offset_s = self.clock_t0_s, self.t_offset_s
            last: tuple[list[np.ndarray], np.ndarray] | None = None
            for stream, (times, rows) in chunks.items():
                try:
                    # ``features`` rows share ``rms``' time arrays (store_features):
                    # the same parts give the same session times, joined once (the
                    # writer only reads the arrays it is handed)
                    if last is not None and _same_parts(times, last[0]):
                        t = last[1]
                    else:
                        t = _session_times(times, t0_s, offset_s)
                    last = (times, t)
                    batches.append((stream, t, _joined_rows(rows)))
                except Exception as exc:  # parts that do not fit together: that stream's fault
                    t_last = _last_t([p - t0_s + offset_s for p in times])
                    self.faults.record("storage", t_last, f"{stream}: {exc}")
        if batches:
            self.append_rows(batches)

    # ----- events and progress ----------------------------------------------------------

    def emit(
        self,
        kind: str,
        t_s: float | None,
        payload: dict[str, Any] | None = None,
        *,
        block_index: int | None = None,
        trial_index: int | None = None,
        store: bool = True,
        publish: bool = True,
    ) -> None:
        """Store an event durably (off-loop) and publish it on "events"."""
        body = dict(payload or {})
        if store:
            try:
                self.writer.append_event(
                    kind, t_s, block_index=block_index, trial_index=trial_index, payload=body
                )
            except Exception as exc:
                self.faults.record("storage", t_s if t_s is not None else math.nan, str(exc))
        if publish:
            # Published in time order: events come from the tick (its deadline), its 1 ms
            # steps, commands (the last step) and the source's thread (no session time);
            # a person reads the log top to bottom, so the published t_s never goes
            # back (the stored event keeps its own time).
            late = t_s is None or not math.isfinite(t_s) or t_s < self._last_event_t_s
            t_pub = self._last_event_t_s if late else float(t_s)  # type: ignore[arg-type]
            self._last_event_t_s = t_pub
            msg = make_event(
                kind, t_pub, self.session_id, body, block_index=block_index,
                trial_index=trial_index,
            )  # fmt: skip
            if kind != "fault":  # faults are collapsed by kind (FaultLog.summary)
                self.recent_events.append(msg)
            self._publish("events", msg)

    def trial_finished(
        self,
        block_index: int,
        trial_index: int,
        outcome: str,
        elapsed_s: float | None,
        near_misses: int | None,
        *,
        title: str,
        n_trials: int,
    ) -> dict[str, Any]:
        """Record a finished trial and return the block's results so far: SR (success
        rate), TR (mean time to reach of the successes, s), NM (mean near misses)."""
        rows = self.block_trials.setdefault(block_index, {})
        rows[trial_index] = (outcome, elapsed_s, near_misses)
        result = block_result(rows.values(), n_trials)
        self.results[f"block-{block_index}"] = {"title": title, **result}
        return result

    def set_progress(self, kind: str, info: dict[str, Any]) -> None:
        """Publish progress of ``kind`` (calibration, acquisition, training, ...)."""
        msg = make_progress(kind, self.session_id, info)
        self.progress[kind] = msg
        self.last_progress = msg
        self._publish("progress", msg)

    def publish(self, topic: str, payload: Payload) -> None:
        self._publish(topic, payload)

    def normalize(self, rows_raw: np.ndarray, normalizer: Any = None) -> np.ndarray | None:
        """Rows normalised by ``normalizer`` (default: the calibration's), or None."""
        n = normalizer if normalizer is not None else self.normalizer
        if n is None or not rows_raw.shape[0]:
            return None
        return n.apply(rows_raw)

    def describe(self) -> dict[str, Any]:
        return {
            "session_id": self.session_id,
            "participant_code": self.participant_code,
            "protocol": self.protocol.name,
            "source": self.source_kind,
            "calibrated": self.normalizer is not None,
            "models": sorted(self.models),
            "steps_done": sorted(self.steps_done),
        }
