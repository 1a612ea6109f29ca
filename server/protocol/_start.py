"""Start point of M's annealing: MTU parameter values in a TOML file.

The paper does not say where its annealing started. A start file gives the model
values of both MTUs (SI units, the names of the bounds file) and where they came
from, e.g. ``protocols/mtu_start.toml``: the parameters trained on a virtual
participant that is in no study (docs/training.md §4, "Start point"). A protocol
names it as ``[training.m] start``; the loader inlines it, so a stored protocol stays
self-contained. The trainer checks that every free value lies in the searched box.
"""

from __future__ import annotations

import math
from pathlib import Path

from pydantic import Field, field_validator

from ._base import StrictModel, read_toml, validate_file
from ._bounds import MTU_PARAMETER_NAMES


class MtuStart(StrictModel):
    """Both MTUs' parameter values [SI] and their provenance."""

    source: str = Field(min_length=1)
    dataset_sha256: str = ""
    extensor: dict[str, float]
    flexor: dict[str, float]

    @field_validator("extensor", "flexor")
    @classmethod
    def _complete_and_finite(cls, v: dict[str, float]) -> dict[str, float]:
        unknown = [n for n in v if n not in MTU_PARAMETER_NAMES]
        if unknown:
            raise ValueError(f"unknown parameter(s) {unknown}; known: {list(MTU_PARAMETER_NAMES)}")
        missing = [n for n in MTU_PARAMETER_NAMES if n not in v]
        if missing:
            raise ValueError(f"missing parameter(s) {missing}")
        bad = [n for n, x in v.items() if not math.isfinite(x)]
        if bad:
            raise ValueError(f"non-finite value(s) for {bad}")
        return v


def load_start(path: str | Path) -> MtuStart:
    """Read and validate a start file; errors name the file and the field."""
    return validate_file(MtuStart, read_toml(path), path)
