"""Hill-type muscle-tendon units (Haeufle et al. 2014) on a link, with activation dynamics.

Readable API (pure, SI units; see docs/mtu.md):

- :class:`MtuParams` (``PARAM_NAMES``, ``from_json``, ``from_array``, ``as_array``,
  ``haeufle2014``), :func:`evaluate` -> :class:`MtuState`, :func:`integrate` ->
  :class:`MtuTrajectory`, :func:`equilibrium_l_ce`;
- activation dynamics: :class:`ActivationConfig`, :func:`activate`,
  :func:`steady_state`, scalar :func:`activation_step`, :func:`delay_step`;
- geometry: :class:`MtuGeometry`, :func:`default_geometry`, scalar
  :func:`mtu_kinematics`, :func:`mtu_length`;
- joint space: :func:`joint_impedance` -> :class:`JointImpedance`, scalar
  :func:`joint_impedance2`, :func:`enforce_impedance`.

The scalar equations for compiled kernels (``register_jitable``, shared by the readable
step of ``server.intent`` and the kernels of ``server.kernels``) are the public module
namespace ``server.mtu.equations`` (``from server.mtu import equations as eq``), with the
scalar ``mtu_kinematics_sc`` and the Newton status flag ``STATUS_NOT_CONVERGED``.
"""

from . import _equations as equations
from ._activation import (
    ActivationConfig,
    activate,
    activation_shape,
    activation_step,
    delay_step,
    steady_state,
)
from ._errors import MtuInputError, MtuParamsError
from ._geometry import (
    EXTENSOR,
    FLEXOR,
    MtuGeometry,
    default_geometry,
    mtu_kinematics,
    mtu_kinematics_sc,
    mtu_length,
)
from ._implicit import STATUS_NOT_CONVERGED
from ._joint import (
    K_MIN_DEFAULT_NM_RAD,
    JointImpedance,
    enforce_impedance,
    joint_impedance,
    joint_impedance2,
)
from ._mtu import A_MIN_DEFAULT, MtuState, MtuTrajectory, equilibrium_l_ce, evaluate, integrate
from ._params import HAEUFLE_2014, PARAM_NAMES, MtuParams

__all__ = [
    "A_MIN_DEFAULT",
    "EXTENSOR",
    "FLEXOR",
    "HAEUFLE_2014",
    "K_MIN_DEFAULT_NM_RAD",
    "PARAM_NAMES",
    "STATUS_NOT_CONVERGED",
    "ActivationConfig",
    "JointImpedance",
    "MtuGeometry",
    "MtuInputError",
    "MtuParams",
    "MtuParamsError",
    "MtuState",
    "MtuTrajectory",
    "activate",
    "activation_shape",
    "activation_step",
    "default_geometry",
    "delay_step",
    "enforce_impedance",
    "equations",
    "equilibrium_l_ce",
    "evaluate",
    "integrate",
    "joint_impedance",
    "joint_impedance2",
    "mtu_kinematics",
    "mtu_kinematics_sc",
    "mtu_length",
    "steady_state",
]
