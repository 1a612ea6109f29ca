"""The searched parameter space of method M: Table-1 bounds -> a unit box -> (2, 19) p.

Per MTU (extensor, flexor) the free entries of the bounds file (``MtuBounds.free_names``:
18 for Table 1 — p1..p18; the issue's "17" miscounts, l_see0 is the only fixed one)
are searched in a unit box, x in [0, 1]: value = lower + x (upper - lower), so that
the annealer's visiting distribution has the same scale in every direction. A bound
with ``relative_to`` bounds a ratio: the model value is ratio x value(reference),
the reference being another (absolute) parameter of the same MTU or ``l_MTU0``
(l_MTU at q = 0 of that MTU's geometry). Fixed entries (l_see0 = 2/3 l_MTU0) are
resolved the same way.

Deviation from Table 1 (recorded with every model): F_eccentric's lower bound 0.5
is raised to ``F_ECCENTRIC_MIN`` = 1.05, because the eccentric branch of the
Haeufle model has a pole at a lengthening speed for F_eccentric <= 1 (MtuParams
rejects it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from server.intent import MConfig
from server.mtu import PARAM_NAMES, MtuParams
from server.protocol import MtuBounds

from ._errors import TrainingSettingsError

F_ECCENTRIC_MIN = 1.05
MTU_NAMES = ("extensor", "flexor")
_IDX = {n: i for i, n in enumerate(PARAM_NAMES)}


@dataclass(frozen=True, slots=True)
class ParameterSpace:
    """Free values of both MTUs in a unit box (``n = 2 x len(free_names)``).

    ``lower``/``upper`` (n,): bounds of the searched values (ratios where relative);
    ``labels`` (n,): "extensor.F_max", ...; ``l_mtu0_m`` (2,): l_MTU(0) per MTU;
    ``deviations``: changes made to the bounds file's numbers, as sentences.
    """

    bounds: MtuBounds
    free_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    labels: tuple[str, ...]
    l_mtu0_m: np.ndarray
    deviations: tuple[str, ...]

    @property
    def n(self) -> int:
        return len(self.labels)

    def values(self, x: np.ndarray) -> np.ndarray:
        """Searched values (n,) from unit-box coordinates x (n,)."""
        return self.lower + np.asarray(x, dtype=np.float64) * (self.upper - self.lower)

    def to_p(self, x: np.ndarray) -> np.ndarray:
        """The (2, 19) parameter array (rows EXT, FLEX) for unit-box coordinates x."""
        v = self.values(x).reshape(2, len(self.free_names))
        p = np.empty((2, len(PARAM_NAMES)))
        params = self.bounds.parameters
        for i in range(2):
            given = dict(zip(self.free_names, v[i], strict=True))
            for name in PARAM_NAMES:  # absolute entries first
                b = params[name]
                if b.relative_to is None:
                    p[i, _IDX[name]] = given[name] if b.is_free else b.fixed  # type: ignore[assignment]
            for name in PARAM_NAMES:
                b = params[name]
                if b.relative_to is not None:
                    ratio = given[name] if b.is_free else b.fixed
                    ref = (
                        self.l_mtu0_m[i] if b.relative_to == "l_MTU0" else p[i, _IDX[b.relative_to]]
                    )
                    p[i, _IDX[name]] = ratio * ref  # type: ignore[operator]
        return p

    def from_p(self, p: np.ndarray, *, clip: bool = True) -> np.ndarray:
        """Unit-box coordinates of a (2, 19) array, clipped into the box unless not ``clip``."""
        params = self.bounds.parameters
        v = np.empty((2, len(self.free_names)))
        for i in range(2):
            for j, name in enumerate(self.free_names):
                b = params[name]
                val = p[i, _IDX[name]]
                if b.relative_to is not None:
                    ref = (
                        self.l_mtu0_m[i] if b.relative_to == "l_MTU0" else p[i, _IDX[b.relative_to]]
                    )
                    val = val / ref
                v[i, j] = val
        width = self.upper - self.lower
        x = np.where(width > 0, (v.ravel() - self.lower) / np.where(width > 0, width, 1.0), 0.0)
        return np.clip(x, 0.0, 1.0) if clip else x

    def config(self, x: np.ndarray, base: MConfig) -> MConfig:
        """``base`` with both MTUs replaced by the parameters at x (validated)."""
        p = self.to_p(x)
        ext = MtuParams.validated(dict(zip(PARAM_NAMES, p[0].tolist(), strict=True)), "extensor")
        flex = MtuParams.validated(dict(zip(PARAM_NAMES, p[1].tolist(), strict=True)), "flexor")
        return base.model_copy(update={"extensor": ext, "flexor": flex})

    def describe(self) -> dict[str, Any]:
        """The bounds as used (after deviations), for the result file."""
        return {
            "file": self.bounds.model_dump(mode="json"),
            "free_per_mtu": len(self.free_names),
            "free_names": list(self.free_names),
            "searched": {
                lab: [float(lo), float(hi)]
                for lab, lo, hi in zip(self.labels, self.lower, self.upper, strict=True)
            },
            "parameterisation": "unit box x in [0,1]: value = lower + x (upper - lower); "
            "relative bounds give ratio x reference",
            "l_mtu0_m": self.l_mtu0_m.tolist(),
            "deviations": list(self.deviations),
        }


def parameter_space(bounds: MtuBounds, config: MConfig) -> ParameterSpace:
    """Resolve ``bounds`` for ``config``'s geometry; applies and records the deviations."""
    free = bounds.free_names
    lo, hi = (list(v) for v in bounds.lower_upper())
    deviations: list[str] = []
    if "F_eccentric" in free:
        j = free.index("F_eccentric")
        if hi[j] <= F_ECCENTRIC_MIN:
            raise TrainingSettingsError(
                f"bounds: parameters.F_eccentric.upper = {hi[j]:g} must exceed "
                f"{F_ECCENTRIC_MIN} (the eccentric branch is singular for F_eccentric <= 1)"
            )
        if lo[j] < F_ECCENTRIC_MIN:
            deviations.append(
                f"F_eccentric lower bound raised from {lo[j]:g} to {F_ECCENTRIC_MIN} "
                "(the eccentric force has a pole at a finite lengthening speed for <= 1)"
            )
            lo[j] = F_ECCENTRIC_MIN
    elif bounds.parameters["F_eccentric"].fixed is not None:
        fx = bounds.parameters["F_eccentric"].fixed
        if fx <= 1.0:  # type: ignore[operator]
            raise TrainingSettingsError(f"bounds: parameters.F_eccentric.fixed = {fx} must be > 1")
    for name, a, b in zip(free, lo, hi, strict=True):
        if a > b:
            raise TrainingSettingsError(f"bounds: parameters.{name}: lower {a:g} > upper {b:g}")
    l0 = np.array([config.geometry_extensor.l_mtu0_m, config.geometry_flexor.l_mtu0_m])
    labels = tuple(f"{m}.{n}" for m in MTU_NAMES for n in free)
    return ParameterSpace(
        bounds=bounds,
        free_names=free,
        lower=np.array(lo * 2, dtype=np.float64),
        upper=np.array(hi * 2, dtype=np.float64),
        labels=labels,
        l_mtu0_m=l0,
        deviations=tuple(deviations),
    )
