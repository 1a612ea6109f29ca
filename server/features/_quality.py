"""Signal quality: non-finite samples, dropouts and saturation, counted and handled.

Handling (documented in docs/acquisition.md, never silent):

- **Non-finite samples** (NaN, ±inf), per channel: replaced by that channel's last
  valid value (0 before any), flagged ``FLAG_NAN`` and counted.
- **Dropouts**: a timestamp step larger than ``gap_factor / fs_hz`` means
  ``round(dt * fs_hz) - 1`` samples are missing. Up to ``max_fill_s`` of them are
  inserted, holding the last sample, at the nominal spacing, flagged
  ``FLAG_FILLED``; the rest of a longer gap is not filled (counted as unfilled)
  and the first sample after it is flagged ``FLAG_AFTER_GAP``. Filling keeps the
  window clock of the feature pipeline aligned with time. Timestamps that do not
  increase are counted (``n_backwards``) and flagged ``FLAG_BACKWARDS``.
- **Saturation**: a channel sitting at a rail (``<= rail_lo`` or ``>= rail_hi``,
  the int8 rails of the Myo by default) for at least ``saturation_run``
  consecutive samples is saturated; those samples (from the run's
  ``saturation_run``-th on, causally) are flagged ``FLAG_SATURATED`` and counted,
  and each run counts once. Values are kept: they cannot be recovered.

Pure: state in, state out; ``QualityState.report`` is the running count.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ._errors import FeatureInputError

FLAG_NAN = 1
FLAG_FILLED = 2
FLAG_SATURATED = 4
FLAG_AFTER_GAP = 8
FLAG_BACKWARDS = 16


class QualityConfig(BaseModel):
    """Thresholds of the quality stage; rails ``None`` disable saturation checks."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    fs_hz: Annotated[float, Field(gt=0, allow_inf_nan=False)]
    gap_factor: Annotated[float, Field(gt=1, allow_inf_nan=False)] = 1.5
    max_fill_s: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.5
    rail_lo: float | None = -128.0
    rail_hi: float | None = 127.0
    saturation_run: Annotated[int, Field(ge=1)] = 3


@dataclass(frozen=True, slots=True)
class QualityReport:
    """Running counts; per-channel tuples have one entry per channel."""

    n_in: int
    n_out: int
    n_nan: tuple[int, ...]
    n_dropouts: int
    n_filled: int
    n_unfilled: int
    n_backwards: int
    n_saturated: tuple[int, ...]
    n_saturation_runs: tuple[int, ...]

    @property
    def clean(self) -> bool:
        """True when nothing at all was detected."""
        return not (
            any(self.n_nan)
            or self.n_dropouts
            or self.n_backwards
            or any(self.n_saturated)
            or any(self.n_saturation_runs)
        )

    def to_dict(self) -> dict:
        """JSON-able counts (for the session record and the CLI)."""
        return {
            "n_in": self.n_in,
            "n_out": self.n_out,
            "n_nan": list(self.n_nan),
            "n_dropouts": self.n_dropouts,
            "n_filled": self.n_filled,
            "n_unfilled": self.n_unfilled,
            "n_backwards": self.n_backwards,
            "n_saturated": list(self.n_saturated),
            "n_saturation_runs": list(self.n_saturation_runs),
        }


@dataclass(frozen=True, slots=True)
class QualityState:
    """``last`` (c,) last output sample, ``last_t_s`` its time (None before any),
    ``run`` (c,) current length of the run at a rail, ``report`` the counts."""

    config: QualityConfig
    last: np.ndarray
    last_t_s: float | None
    run: np.ndarray
    report: QualityReport

    @classmethod
    def initial(cls, config: QualityConfig, n_channels: int) -> QualityState:
        zero = (0,) * n_channels
        return cls(
            config=config,
            last=np.zeros(n_channels),
            last_t_s=None,
            run=np.zeros(n_channels, dtype=np.int64),
            report=QualityReport(0, 0, zero, 0, 0, 0, 0, zero, zero),
        )


@dataclass(frozen=True, slots=True)
class QualityResult:
    """Cleaned chunk: ``t_s`` (m,), ``samples`` (m, c) finite, ``flags`` (m,) uint8 bitmask."""

    t_s: np.ndarray
    samples: np.ndarray
    flags: np.ndarray


def _hold_nonfinite(x: np.ndarray, last: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    bad = ~np.isfinite(x)
    if not bad.any():
        return x, bad
    n = x.shape[0]
    idx = np.where(bad, -1, np.arange(n)[:, None])
    idx = np.maximum.accumulate(idx, axis=0)  # index of the last valid sample, -1 if none
    held = np.where(idx >= 0, x[np.maximum(idx, 0), np.arange(x.shape[1])], last[None, :])
    return held, bad


def _fill_gaps(
    t: np.ndarray, x: np.ndarray, state: QualityState
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int, int, int]:
    cfg = state.config
    n = t.shape[0]
    prev_t = np.concatenate(([t[0] if state.last_t_s is None else state.last_t_s], t[:-1]))
    dt = t - prev_t
    if state.last_t_s is None:
        dt[0] = 1.0 / cfg.fs_hz
    backwards = dt <= 0
    missing = np.where(dt > cfg.gap_factor / cfg.fs_hz, np.rint(dt * cfg.fs_hz) - 1, 0)
    missing = np.maximum(missing, 0).astype(np.int64)
    fill = np.minimum(missing, round(cfg.max_fill_s * cfg.fs_hz))
    flags_in = np.where(backwards, FLAG_BACKWARDS, 0) | np.where(missing > fill, FLAG_AFTER_GAP, 0)
    n_drop, n_fill = int(np.count_nonzero(missing)), int(fill.sum())
    n_unfilled, n_back = int((missing - fill).sum()), int(np.count_nonzero(backwards))
    if n_fill == 0:
        return t, x, flags_in.astype(np.uint8), n_drop, n_fill, n_unfilled, n_back
    reps = fill + 1
    seg = np.repeat(np.arange(n), reps)  # input sample each output row belongs to
    offset = np.arange(seg.size) - np.repeat(np.cumsum(reps) - reps, reps)
    is_fill = offset < fill[seg]
    prev_x = np.concatenate((state.last[None, :], x[:-1]), axis=0)
    samples = np.where(is_fill[:, None], prev_x[seg], x[seg])
    times = np.where(is_fill, prev_t[seg] + (offset + 1) / cfg.fs_hz, t[seg])
    flags = np.where(is_fill, FLAG_FILLED, flags_in[seg]).astype(np.uint8)
    return times, samples, flags, n_drop, n_fill, n_unfilled, n_back


def _clean_chunk(
    t: np.ndarray, x: np.ndarray, state: QualityState
) -> tuple[QualityResult, QualityState] | None:
    """The result of a chunk with nothing to handle (all samples finite, no gap, no
    backward step, no sample at a rail), else None. The engine reads chunks of one or
    two samples every tick: this path does a few array reductions instead of the
    general one's several dozen small-array operations, and returns what it would."""
    cfg = state.config
    if not np.isfinite(x).all():
        return None
    gap_s = cfg.gap_factor / cfg.fs_hz
    if t.shape[0] <= 4:  # the engine's chunks: Python floats cost less than np.diff
        prev = state.last_t_s
        for now in t.tolist():
            if prev is not None and not (0.0 < now - prev <= gap_s):
                return None
            prev = now
    else:
        dt = np.diff(t) if state.last_t_s is None else np.diff(t, prepend=state.last_t_s)
        if not (dt.min() > 0 and dt.max() <= gap_s):
            return None
    run = state.run
    if cfg.rail_lo is not None or cfg.rail_hi is not None:
        if cfg.rail_lo is not None and x.min() <= cfg.rail_lo:
            return None
        if cfg.rail_hi is not None and x.max() >= cfg.rail_hi:
            return None
        if run.any():  # a run at a rail ends with this chunk's first sample
            run = np.zeros_like(run)
    rep = state.report
    n = x.shape[0]
    report = QualityReport(
        rep.n_in + n,
        rep.n_out + n,
        rep.n_nan,
        rep.n_dropouts,
        rep.n_filled,
        rep.n_unfilled,
        rep.n_backwards,
        rep.n_saturated,
        rep.n_saturation_runs,
    )
    new_state = QualityState(state.config, x[-1].copy(), float(t[-1]), run, report)
    return QualityResult(t, x, np.zeros(n, dtype=np.uint8)), new_state


def check_quality(
    t_s: np.ndarray, samples: np.ndarray, state: QualityState
) -> tuple[QualityResult, QualityState]:
    """Check and clean one chunk: ``t_s`` (n,) [s], ``samples`` (n, c) raw values."""
    t = np.asarray(t_s, dtype=np.float64)
    x = np.asarray(samples, dtype=np.float64)
    c = state.last.shape[0]
    if x.ndim != 2 or x.shape[1] != c or t.shape != (x.shape[0],):
        raise FeatureInputError(
            f"samples/t_s: expected shapes (n, {c}) and (n,), got {x.shape} and {t.shape}"
        )
    if x.shape[0] == 0:
        return QualityResult(t, x, np.zeros(0, dtype=np.uint8)), state
    if not np.isfinite(t).all():
        raise FeatureInputError("t_s: timestamps must be finite")
    cfg = state.config
    clean = _clean_chunk(t, x, state)
    if clean is not None:
        return clean
    held, bad = _hold_nonfinite(x, state.last)
    times, out, flags, n_drop, n_fill, n_unfilled, n_back = _fill_gaps(t, held, state)
    if n_fill == 0:
        flags = flags | np.where(bad.any(axis=1), FLAG_NAN, 0).astype(np.uint8)
    else:  # NaN flags belong to the original rows, which are the non-filled ones
        orig = (flags & FLAG_FILLED) == 0
        nan_rows = np.zeros(out.shape[0], dtype=bool)
        nan_rows[orig] = bad.any(axis=1)
        flags = flags | np.where(nan_rows, FLAG_NAN, 0).astype(np.uint8)

    run = state.run
    n_sat = np.zeros(c, dtype=np.int64)
    n_runs = np.zeros(c, dtype=np.int64)
    if cfg.rail_lo is not None or cfg.rail_hi is not None:
        at_rail = np.zeros(out.shape, dtype=bool)
        if cfg.rail_lo is not None:
            at_rail |= out <= cfg.rail_lo
        if cfg.rail_hi is not None:
            at_rail |= out >= cfg.rail_hi
        m = out.shape[0]
        ar = np.arange(m)[:, None]
        # run length ending at each row: row index minus the last row off the rail
        last_off = np.maximum.accumulate(np.where(at_rail, -1 - run[None, :], ar), axis=0)
        lengths = np.where(at_rail, ar - last_off, 0)
        sat = lengths >= cfg.saturation_run
        n_sat = sat.sum(axis=0)
        n_runs = (lengths == cfg.saturation_run).sum(axis=0)
        flags = flags | np.where(sat.any(axis=1), FLAG_SATURATED, 0).astype(np.uint8)
        run = lengths[-1].astype(np.int64)

    rep = state.report
    report = QualityReport(
        n_in=rep.n_in + x.shape[0],
        n_out=rep.n_out + out.shape[0],
        n_nan=tuple(int(a + b) for a, b in zip(rep.n_nan, bad.sum(axis=0), strict=True)),
        n_dropouts=rep.n_dropouts + n_drop,
        n_filled=rep.n_filled + n_fill,
        n_unfilled=rep.n_unfilled + n_unfilled,
        n_backwards=rep.n_backwards + n_back,
        n_saturated=tuple(int(a + b) for a, b in zip(rep.n_saturated, n_sat, strict=True)),
        n_saturation_runs=tuple(
            int(a + b) for a, b in zip(rep.n_saturation_runs, n_runs, strict=True)
        ),
    )
    new_state = replace(
        state, last=out[-1].copy(), last_t_s=float(times[-1]), run=run, report=report
    )
    return QualityResult(times, out, flags), new_state
