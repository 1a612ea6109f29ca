"""Normalisation by the per-channel training maximum, and channel selection (DESIGN §3.1).

Which channels feed which method is not decided here: the protocol's ``[channels]``
(``server.protocol.Channels``) is the one channel map.

``Normalizer.fit`` takes the RMS features of a training (calibration) recording
and keeps each channel's maximum; ``apply`` divides by it and clips to
``[floor, 1]``: the muscle model is singular at zero activation, hence the
floor (default 0.005), and online values above the training maximum saturate
at 1.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from ._errors import FeatureInputError
from ._kernel import normalise_into

DEFAULT_FLOOR = 0.005


class Normalizer(BaseModel):
    """Per-channel maxima ``max_per_channel`` (feature units, > 0) and ``floor`` in (0, 1)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    max_per_channel: tuple[Annotated[float, Field(gt=0, allow_inf_nan=False)], ...]
    floor: Annotated[float, Field(gt=0, lt=1)] = DEFAULT_FLOOR
    channel_names: tuple[str, ...] | None = None

    @model_validator(mode="after")
    def _check(self) -> Normalizer:
        if not self.max_per_channel:
            raise ValueError("max_per_channel: needs at least one channel")
        if self.channel_names is not None and len(self.channel_names) != len(self.max_per_channel):
            raise ValueError("channel_names: one name per channel of max_per_channel")
        return self

    @property
    def n_channels(self) -> int:
        return len(self.max_per_channel)

    @classmethod
    def fit(
        cls,
        features: np.ndarray,
        floor: float = DEFAULT_FLOOR,
        channel_names: Sequence[str] | None = None,
    ) -> Normalizer:
        """Maxima of ``features`` (k, c) over its rows; a channel whose maximum is not
        positive (a dead channel) is an error naming it."""
        f = np.asarray(features, dtype=np.float64)
        if f.ndim != 2 or f.shape[0] == 0 or f.shape[1] == 0:
            raise FeatureInputError(f"features: expected shape (k >= 1, c >= 1), got {f.shape}")
        if not np.isfinite(f).all():
            raise FeatureInputError("features: contain non-finite values")
        mx = f.max(axis=0)
        dead = np.flatnonzero(mx <= 0)
        if dead.size:
            names = channel_names or [f"ch{i + 1}" for i in range(f.shape[1])]
            raise FeatureInputError(
                f"features: channel {names[dead[0]]} has no positive value in the training "
                "recording; cannot normalise by its maximum"
            )
        try:
            return cls(
                max_per_channel=tuple(float(v) for v in mx),
                floor=floor,
                channel_names=None if channel_names is None else tuple(channel_names),
            )
        except ValidationError as exc:
            raise FeatureInputError(str(exc)) from None

    def apply(self, rows: np.ndarray) -> np.ndarray:
        """``rows`` (k, c) or (c,) divided by the maxima, clipped to [floor, 1]."""
        r = rows
        if type(r) is not np.ndarray or r.dtype is not _F64:  # else asarray returns r itself
            r = np.asarray(rows, dtype=np.float64)
        mpc = self.max_per_channel
        hit = _MAXIMA.get(id(mpc))  # _maxima's lookup, inline: this runs every few ticks
        maxima = hit[1] if hit is not None and hit[0] is mpc else _maxima(mpc)
        shape = r.shape
        if len(shape) == 2 and shape[1] == maxima.shape[0]:
            # the live path (a row or two every 40 ms): one compiled pass, same numbers
            out = np.empty(shape)
            if normalise_into(r, maxima, self.floor, out):
                return out
            raise FeatureInputError("rows: contain non-finite values")
        if shape[-1] != maxima.shape[0]:
            raise FeatureInputError(
                f"rows: expected {self.n_channels} channels, got shape {r.shape}"
            )
        if len(shape) == 1:
            out = np.empty(shape)
            if not normalise_into(r.reshape(1, -1), maxima, self.floor, out.reshape(1, -1)):
                raise FeatureInputError("rows: contain non-finite values")
            return out
        if not np.isfinite(r).all():
            raise FeatureInputError("rows: contain non-finite values")
        return np.clip(r / maxima, self.floor, 1.0)

    def select(self, indices: Sequence[int]) -> Normalizer:
        """The normaliser of a channel subset (0-based ``indices``)."""
        idx = check_indices(indices, self.n_channels)
        names = None if self.channel_names is None else tuple(self.channel_names[i] for i in idx)
        return Normalizer(
            max_per_channel=tuple(self.max_per_channel[i] for i in idx),
            floor=self.floor,
            channel_names=names,
        )

    def to_json(self) -> str:
        return self.model_dump_json()

    @classmethod
    def from_json(cls, text: str | bytes) -> Normalizer:
        try:
            return cls.model_validate_json(text)
        except ValidationError as exc:
            raise FeatureInputError(f"normalizer JSON: {exc}") from None


_F64 = np.dtype(np.float64)
# max_per_channel tuple's id -> (that tuple, its maxima array); the tuple is held, so
# its id cannot be reused while it is cached. Cheaper than hashing 8 floats per call.
_MAXIMA: dict[int, tuple[tuple[float, ...], np.ndarray]] = {}


def _maxima(max_per_channel: tuple[float, ...]) -> np.ndarray:
    """The maxima as a read-only array (c,), converted once per normaliser."""
    hit = _MAXIMA.get(id(max_per_channel))
    if hit is not None and hit[0] is max_per_channel:
        return hit[1]
    out = np.asarray(max_per_channel, dtype=np.float64)
    out.flags.writeable = False
    if len(_MAXIMA) >= 256:
        _MAXIMA.clear()
    _MAXIMA[id(max_per_channel)] = (max_per_channel, out)
    return out


def check_indices(indices: Sequence[int], n_channels: int) -> tuple[int, ...]:
    """Validate 0-based channel indices (unique, in range)."""
    idx = tuple(int(i) for i in indices)
    if not idx:
        raise FeatureInputError("channels: select at least one channel")
    if len(set(idx)) != len(idx):
        raise FeatureInputError(f"channels: duplicate channel in {idx}")
    bad = [i for i in idx if not 0 <= i < n_channels]
    if bad:
        raise FeatureInputError(
            f"channels: index {bad[0]} out of range for {n_channels} channels (0-based)"
        )
    return idx


def channels_from_one_based(channels: Sequence[int], n_channels: int = 8) -> tuple[int, ...]:
    """1-based channel numbers as printed on the armband -> 0-based indices."""
    ch = tuple(int(c) for c in channels)
    bad = [c for c in ch if not 1 <= c <= n_channels]
    if bad:
        raise FeatureInputError(f"channels: channel {bad[0]} not in 1..{n_channels} (1-based)")
    return check_indices([c - 1 for c in ch], n_channels)


def select_channels(rows: np.ndarray, indices: Sequence[int]) -> np.ndarray:
    """Columns ``indices`` (0-based) of ``rows`` (k, c) or (c,)."""
    r = np.asarray(rows)
    idx = check_indices(indices, r.shape[-1])
    return r[..., list(idx)]
