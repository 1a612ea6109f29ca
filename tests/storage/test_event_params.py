"""``event_params`` (the loop-side check and encoding of a stored event) gives the
parameters and the errors of its earlier form, kept here as the reference: every field
checked through ``_finite``/``_opt_int``/``_opt_json`` with its name formatted up front,
and ``json.dumps`` called with the canonical options each time."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest

from server.storage import _sql_write as sw
from server.storage._jsonutil import _default
from server.storage._records import Event


def _ref_dumps(obj: object, *, field: str) -> str:
    try:
        return json.dumps(
            obj,
            sort_keys=True,
            separators=(",", ":"),
            ensure_ascii=False,
            allow_nan=False,
            default=_default,
        )
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{field}: cannot be stored as JSON ({exc})") from None


def _ref_event_params(ev: Event, wall_utc: str) -> tuple[Any, ...]:
    kind = sw._text(ev.kind, "event kind")
    payload = ev.payload
    return (
        sw._finite(ev.t_s, f"event {kind!r} t_s"),
        wall_utc,
        kind,
        sw._opt_int(ev.block_index, f"event {kind!r} block_index"),
        sw._opt_int(ev.trial_index, f"event {kind!r} trial_index"),
        None if payload is None else _ref_dumps(payload, field=f"event {kind!r} payload"),
    )


_TIMES: list[Any] = [None, 0.0, -0.0, 1.5, 1e300, 3, np.float64(2.25), np.float32(0.1), True,
                     math.nan, math.inf, -math.inf, np.float64(math.nan), "1.0"]  # fmt: skip
_INDICES: list[Any] = [None, 0, 7, -1, np.int64(3), np.int32(2), True, False, 1.0, "2"]
_PAYLOADS: list[Any] = [
    None, {}, {"b": 1, "a": [1, 2.5, None]}, {"x": np.arange(3), "y": np.float64(0.5)},
    {"t": (1, 2), "s": "é✓"}, {"bad": math.nan}, {"obj": object()}, [1, {"z": 0, "a": 1}],
    {"k": np.int64(4), "f": {0.1, 0.2}.__class__([0.5])}, "text", 3,
]  # fmt: skip


def _outcome(fn: Any, ev: Event) -> tuple[str, Any]:
    try:
        return "ok", fn(ev, "2026-12-24T00:00:00.000000+00:00")
    except Exception as exc:  # the very error: type and message
        return type(exc).__name__, str(exc)


@pytest.mark.parametrize("kind", ["trial_start", "x", "", None])
def test_event_params_equal_the_reference(kind: Any) -> None:
    n = 0
    for t_s in _TIMES:
        for bi in _INDICES:
            for payload in _PAYLOADS:
                ti = _INDICES[(n * 7) % len(_INDICES)]
                ev = Event(kind, t_s, bi, ti, payload)
                got, ref = _outcome(sw.event_params, ev), _outcome(_ref_event_params, ev)
                assert got == ref, (t_s, bi, ti, payload)
                if got[0] == "ok":  # the same types too (a float stays a float)
                    assert [type(v) for v in got[1]] == [type(v) for v in ref[1]]
                n += 1
    assert n == len(_TIMES) * len(_INDICES) * len(_PAYLOADS)
