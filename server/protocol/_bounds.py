"""Bounds of the trained MTU parameters (paper Table 1, as read in reference/table1.md).

One entry per model parameter of the Haeufle-2014 MTU. An entry is either free
(``lower``/``upper``) or ``fixed``. With ``relative_to`` the numbers bound a
*ratio*: the model value is ``ratio * value(relative_to)``, where
``relative_to`` names another parameter or ``l_MTU0`` (l_MTU at q = 0). Without
it they bound the model parameter itself (several model parameters, e.g.
``F_pee`` and ``L_pee0``, are already dimensionless ratios in the model).
The training code maps the free entries to its 18 values per MTU (36 for the pair).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from pydantic import Field, model_validator

from ._base import StrictModel, field_error, read_toml, validate_file

# Model parameter names of one MTU, in the order of reference/haeufle2014.md.
MTU_PARAMETER_NAMES: tuple[str, ...] = (
    "F_max",
    "l_ce_opt",
    "dW_des",
    "dW_asc",
    "nu_ce_des",
    "nu_ce_asc",
    "A_rel0",
    "B_rel0",
    "S_eccentric",
    "F_eccentric",
    "L_pee0",
    "nu_pee",
    "F_pee",
    "l_see0",
    "dU_see_nll",
    "dU_see_l",
    "dF_see0",
    "D_se",
    "R_se",
)

# Quantities a bound may be relative to, besides the parameters themselves.
GEOMETRY_REFERENCES: tuple[str, ...] = ("l_MTU0",)

_finite = Field(allow_inf_nan=False)


class ParameterBound(StrictModel):
    """Bounds of one parameter: free (``lower`` <= ``upper``) or ``fixed``."""

    lower: Annotated[float, _finite] | None = None
    upper: Annotated[float, _finite] | None = None
    fixed: Annotated[float, _finite] | None = None
    relative_to: str | None = None
    unit: str = "1"
    paper: str = ""
    note: str = ""

    @model_validator(mode="after")
    def _check(self) -> ParameterBound:
        free = self.lower is not None or self.upper is not None
        if self.fixed is not None and free:
            raise field_error("fixed", "give either fixed or lower/upper, not both")
        if self.fixed is None:
            if self.lower is None or self.upper is None:
                missing = "lower" if self.lower is None else "upper"
                raise field_error(missing, "required field missing (or give fixed)")
            if self.lower > self.upper:
                raise field_error(
                    "lower", f"lower ({self.lower:g}) must be <= upper ({self.upper:g})"
                )
        return self

    @property
    def is_free(self) -> bool:
        """True when the parameter is optimised (has lower/upper)."""
        return self.fixed is None


class MtuConstraints(StrictModel):
    """The paper's additional constraints (§ optimisation), as numbers the trainer applies."""

    width_sum_below_l_ce_init: bool = True
    l_ce_min_rel_opt: Annotated[float, Field(gt=0, lt=1)] = 0.001
    l_ce_max_rel_free: Annotated[float, Field(gt=0, le=1)] = 0.95
    max_tendon_stretch_rel: Annotated[float, Field(gt=0)] = 0.1


class MtuBounds(StrictModel):
    """Bounds of all 19 MTU parameters (applied to each MTU) plus the constraints."""

    source: str = ""
    parameters: dict[str, ParameterBound]
    constraints: MtuConstraints = MtuConstraints()

    @model_validator(mode="after")
    def _check_names(self) -> MtuBounds:
        unknown = [n for n in self.parameters if n not in MTU_PARAMETER_NAMES]
        if unknown:
            raise field_error(f"parameters.{unknown[0]}", "unknown MTU parameter name")
        missing = [n for n in MTU_PARAMETER_NAMES if n not in self.parameters]
        if missing:
            raise field_error("parameters", f"missing parameter(s): {', '.join(missing)}")
        for name, bound in self.parameters.items():
            ref = bound.relative_to
            if ref is None:
                continue
            if ref == name:
                raise field_error(
                    f"parameters.{name}.relative_to", "a bound cannot be relative to itself"
                )
            if ref in GEOMETRY_REFERENCES:
                continue
            if ref not in self.parameters:
                allowed = ", ".join((*MTU_PARAMETER_NAMES, *GEOMETRY_REFERENCES))
                raise field_error(
                    f"parameters.{name}.relative_to",
                    f"unknown reference '{ref}' (allowed: {allowed})",
                )
            if self.parameters[ref].relative_to is not None:
                # One level only: the trainer resolves a ratio against an absolute value.
                raise field_error(
                    f"parameters.{name}.relative_to",
                    f"'{ref}' is itself relative; chains are not allowed",
                )
        return self

    @property
    def free_names(self) -> tuple[str, ...]:
        """Names of the optimised parameters, in MTU_PARAMETER_NAMES order (18 for Table 1)."""
        return tuple(n for n in MTU_PARAMETER_NAMES if self.parameters[n].is_free)

    def lower_upper(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(lower, upper) of the free parameters in ``free_names`` order (ratios where relative)."""
        free = [self.parameters[n] for n in self.free_names]
        return tuple(b.lower for b in free), tuple(b.upper for b in free)  # type: ignore[misc]


def load_bounds(path: str | Path) -> MtuBounds:
    """Read and validate an MTU bounds TOML file; errors name the file and the parameter."""
    return validate_file(MtuBounds, read_toml(path), path)
