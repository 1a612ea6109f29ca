"""Canonical JSON for stored payloads and content hashes."""

from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np


def _default(obj: object) -> Any:
    # numpy values arrive from the numerical core; store them as plain JSON.
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, tuple | set | frozenset):
        return list(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


# One encoder for every call: ``json.dumps`` with these options builds a JSONEncoder
# per call (each stored event pays it); ``encode`` keeps no state between calls.
_ENCODER = json.JSONEncoder(
    sort_keys=True,
    separators=(",", ":"),
    ensure_ascii=False,
    allow_nan=False,
    default=_default,
)


def dumps(obj: object, *, field: str = "payload") -> str:
    """Canonical JSON text (sorted keys, no spaces, no NaN); ValueError names ``field``."""
    try:
        return _ENCODER.encode(obj)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{field}: cannot be stored as JSON ({exc})") from None


def loads(text: str | None) -> Any:
    """Parse stored JSON; ``None`` (SQL NULL) stays ``None``."""
    return None if text is None else json.loads(text)


def sha256_of(text: str) -> str:
    """Hex SHA-256 of the UTF-8 bytes of ``text`` (a canonical JSON string)."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
